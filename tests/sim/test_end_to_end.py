"""A scripted host (protocol/ and python-can, no controller) against the simulator, in this
process and as separate processes over unixcan.

Force at a stall: in profile velocity mode the close drive runs into the cylinder until the
current sits at its 0x6073 limit; the contact forces in the truth then equal the statics
(`sim.model.statics.two_point_forces`) for the torque that current gives at theta1. Tolerance
2 %: the plant meets the statics within 2 % at rest (tests/plant/test_gripper.py), and the last
approach is slow (200 rpm at the motor) because the self-locking worm keeps whatever force the
rotor's momentum adds at impact (closing at 3000 rpm to the end, the proximal force ends 30 %
and the intermediate 120 % above the statics; at 200 rpm both are within 0.3 %).
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from protocol import EmcyCode, NmtCommand, PowerState, Statusword
from sim.model import Cylinder, Side, TwoPointGrasp, finger_pose, two_point_forces, two_point_grasp
from sim.plant import load_actuators
from sim.plant.gripper_data import plant_params
from sim.scene import load_scene, resolve_scene
from sim.scene_types import Scene
from sim.truth import Truth, finger_part
from tests.sim.client import NODES, ScriptedClient
from tests.sim.conftest import open_peer

LIMIT_PER_MILLE = 1079  # 0.30 A of the close motor's 278 mA rated current
HOST_HEARTBEAT_MS = 150


def statics_scene(tmp_path: Path) -> Path:
    """cylinder_adaptive without gravity and friction, which the statics model leaves out,
    and the fingers starting nearer (theta1 -5 deg: the first touch is near +1 deg)."""
    (tmp_path / "weightless.yaml").write_text("finger:\n  gravity_m_s2: [0.0, 0.0]\n")
    text = resolve_scene("cylinder_adaptive").read_text()
    text = text.replace("friction: 0.5", "friction: 0.0")
    text = text.replace("theta1_deg: -30.0", "theta1_deg: -5.0")
    text = text.replace("gripper:\n", "gripper:\n  params: weightless.yaml\n", 1)
    path = tmp_path / "cylinder_statics.yaml"
    path.write_text(text)
    return path


async def configure(host: ScriptedClient, close_limit: int) -> None:
    for node in NODES:
        await host.sdo_write(node, 0x6060, 0, 3, 1)  # profile velocity
        await host.sdo_write(node, 0x6073, 0, close_limit if node == 1 else 1000, 2)
        await host.enable(node)
    host.nmt(NmtCommand.START)


async def close_until_stalled(host: ScriptedClient) -> None:
    """Fast to just short of the cylinder, slower, then slow into it until the drive stalls."""
    counts_per_deg = 2048 * 840 / 360.0
    for velocity_rpm, until_deg in ((3000, -3.0), (1000, 6.0), (200, math.inf)):
        await host.sdo_write(1, 0x60FF, 0, velocity_rpm, 4)
        still = 0
        for _ in range(6000):
            close = (await host.cycle())[1]
            if close.position_counts > until_deg * counts_per_deg:
                break
            still = still + 1 if close.velocity_rpm == 0 else 0
            if still == 25:
                return
    raise AssertionError("the close drive never stalled")


def torque_per_finger_nm(limit_a: float) -> float:
    """The close motor at `limit_a`, stalled (no friction torque at rest), through the
    gearhead and the worm driving forward, shared by the two worm wheels."""
    close = load_actuators().close
    motor_nm = close.motor.torque_constant_nm_per_a * limit_a
    wheels_nm = (
        motor_nm
        * close.gearhead.ratio
        * close.gearhead.efficiency
        * close.worm.ratio
        * close.worm.forward_efficiency
    )
    return wheels_nm / close.wheels


def statics_at_rest(scene: Scene, truth: Truth, torque_nm: float) -> tuple[float, float]:
    """Eq. 16 at the plant's resting configuration of the right finger and its contact points."""
    geom = scene.params.finger.geometry
    half = scene.params.palm_spacing_m / 2.0
    pose = finger_pose(geom, truth.theta1_rad, truth.theta3_rad[1], truth.theta4_rad[1])
    points = {}
    for phalanx in ("AB", "BCK"):
        (contact,) = [
            c for c in truth.contacts if finger_part(Side.RIGHT, phalanx) in (c.on, c.against)
        ]
        points[phalanx] = (contact.point_m[0] - half, contact.point_m[1])
    b = pose.points["B"]
    grasp = TwoPointGrasp(
        truth.theta1_rad,
        pose.theta2_rad,
        truth.theta4_rad[1],
        math.hypot(*points["AB"]),
        math.hypot(points["BCK"][0] - b[0], points["BCK"][1] - b[1]),
    )
    return two_point_forces(geom, scene.params.finger.spring, grasp, torque_nm)


async def test_closing_on_a_cylinder_stalls_at_the_limit_with_the_statics_forces(
    transport: str, tmp_path: Path
) -> None:
    path = statics_scene(tmp_path)
    # pure lockstep: a host stalled by a busy machine must not set the plant running on
    async with open_peer(transport, path, tmp_path, sync_timeout_s=30.0) as peer:
        await peer.start()
        async with ScriptedClient(peer.host_bus) as host:
            await host.wait_boot_ups(timeout_s=peer.boot_timeout_s)
            rated_ma = await host.sdo_read_int(1, 0x6075)
            await configure(host, LIMIT_PER_MILLE)
            await close_until_stalled(host)
            close = (await host.cycle())[1]
            assert close.state is PowerState.OPERATION_ENABLED
            assert close.statusword & Statusword.INTERNAL_LIMIT_ACTIVE  # the current limit holds
            assert close.current_per_mille == pytest.approx(LIMIT_PER_MILLE, abs=2)
            assert close.velocity_rpm == 0
        truth = await peer.stop()
    assert truth is not None
    scene = load_scene(path)
    f1, f2 = statics_at_rest(scene, truth, torque_per_finger_nm(LIMIT_PER_MILLE * rated_ma * 1e-6))
    for side in Side:
        assert truth.force_on(side, "AB") == pytest.approx(f1, rel=0.02), side.name
        assert truth.force_on(side, "BCK") == pytest.approx(f2, rel=0.02), side.name
    assert f1 > 4.0 and f2 > 4.0  # a real two-point grasp, not two touches
    # and the plant rests where the scene's geometry says: the statics' grasp of a cylinder
    # grown by the phalanges' half thickness
    (cylinder,) = scene.objects
    half_thickness_m = plant_params(scene.params, load_actuators(), []).link_radius_m
    center = (cylinder.x_m - scene.params.palm_spacing_m / 2.0, cylinder.y_m)
    nominal = two_point_grasp(
        scene.params.finger.geometry, Cylinder(0.5 * cylinder.width_m + half_thickness_m, center)
    )
    assert truth.theta1_rad == pytest.approx(nominal.theta1_rad, abs=math.radians(0.5))
    assert truth.theta4_rad[1] == pytest.approx(nominal.theta4_rad, abs=math.radians(0.5))


async def test_a_restarted_simulator_sends_its_boot_up_messages_again(
    transport: str, tmp_path: Path
) -> None:
    async with open_peer(transport, resolve_scene("empty"), tmp_path) as peer:
        await peer.start()
        async with ScriptedClient(peer.host_bus) as host:
            await host.wait_boot_ups(timeout_s=peer.boot_timeout_s)
            await host.enable(1)
            await peer.restart()
            await host.wait_boot_ups(timeout_s=peer.boot_timeout_s)
            # a fresh power-on: the drive is back in switch on disabled
            assert await host.state(1) is PowerState.SWITCH_ON_DISABLED


async def test_a_silent_host_is_noticed_and_every_drive_quick_stops(
    transport: str, tmp_path: Path
) -> None:
    """The host sets up its heartbeat consumers, starts closing, then falls silent: no SYNC,
    no heartbeat. The simulator runs on in real time and each drive's consumer expires."""
    async with open_peer(transport, resolve_scene("empty"), tmp_path) as peer:
        await peer.start()
        async with ScriptedClient(peer.host_bus) as host:
            await host.wait_boot_ups(timeout_s=peer.boot_timeout_s)
            for node in NODES:
                await host.sdo_write(node, 0x1016, 1, (0x7F << 16) | HOST_HEARTBEAT_MS, 4)
            host.heartbeat()
            await configure(host, 1000)
            await host.sdo_write(1, 0x60FF, 0, 3000, 4)
            for _ in range(50):
                close = (await host.cycle())[1]
                host.heartbeat()
            assert close.velocity_rpm >= 900  # closing (ramping up) when the host falls silent
            # now silent: the EMCYs come on their own
            await host.wait_emcys(NODES, EmcyCode.HEARTBEAT_ERROR, timeout_s=10.0)
            # 0x6007 = 3 (quick stop), 0x605A = 2: after the ramp, switch on disabled
            for node in NODES:
                await host.wait_state(node, PowerState.SWITCH_ON_DISABLED)
            first = await host.sdo_read_int(1, 0x6064, signed=True)
            await asyncio.sleep(0.1)  # the plant runs on meanwhile; the worm holds theta1
            assert await host.sdo_read_int(1, 0x606C, signed=True) == 0
            assert await host.sdo_read_int(1, 0x6064, signed=True) == first


async def test_an_open_gripper_drops_its_object_while_the_host_is_silent(
    transport: str, tmp_path: Path
) -> None:
    """No SYNC ever comes: after the wall-clock timeout the plant runs on in real time, and a
    box between the open fingers, with nothing under it, falls (gravity along +y)."""
    scene = tmp_path / "drop.yaml"
    scene.write_text(
        "objects: [{name: box, shape: box, width_mm: 40, height_mm: 40, y_mm: 100, mass_g: 50}]\n"
    )
    async with open_peer(transport, scene, tmp_path) as peer:
        await peer.start()
        async with ScriptedClient(peer.host_bus) as host:
            await host.wait_boot_ups(timeout_s=peer.boot_timeout_s)
            await asyncio.sleep(0.6)  # silent: 0.2 s to notice, then real time
        truth = await peer.stop()
    assert truth is not None and truth.time_s > 0.1
    (box,) = truth.objects
    assert box.y_m - 0.100 > 0.010
    assert not truth.touching("box") & {"left.AB", "right.AB", "left.KHI", "right.KHI"}
