"""Contact-lift of a coin from the table (Fig. 20b), end to end against the truth.

coin_table (Fig. 20b): the arm starts its 30 mm lift at 10 mm/s once the pinch is done (the
pinch takes 4.5-5.5 s of plant time after homing; the lift starts 9.0 s after power-on), and
`contact_lift` is told that speed. An arm program would start the lift when the status phase
turns to "lifting"; the scene's arm is scripted, so the test gives it a delay instead.
"""

from __future__ import annotations

import asyncio
import statistics
from dataclasses import dataclass

import pytest

from controller.gripper_client import GraspResult, Status
from controller.state_machine import State
from sim.model.kinematics import Side
from sim.truth import Truth
from tests.e2e.conftest import GripperFactory, Rig, scene_after_homing
from tests.e2e.forces import FORCE_TOLERANCE, pad_normal_force_n, touched_phalanges

FORCE_N = 3.0
Z_SPEED_M_S = 0.010
COIN_ON_TABLE_Y_M = 0.149125  # its centre, in coin_table.yaml



@dataclass(frozen=True, slots=True)
class Lift:
    result: GraspResult
    lifted: Status  # the first status with the arm's 30 mm done
    truth: Truth  # then
    pad_forces_n: tuple[float, ...]  # right pad on the coin, at each status of the last 10 mm


async def lift_the_coin(rig: Rig) -> Lift:
    await rig.gripper.home()
    lift = asyncio.create_task(rig.gripper.contact_lift(Z_SPEED_M_S, FORCE_N))
    forces: list[float] = []

    def lifted(_: Status) -> bool:
        truth = rig.truth()
        if -0.030 < truth.palm_offset_m <= -0.020:  # the tips are 15 mm off the table
            forces.append(pad_normal_force_n(truth, Side.RIGHT, "coin"))
        return truth.palm_offset_m <= -0.0299

    status = await rig.wait_status(lifted)
    return Lift(await lift, status, rig.truth(), tuple(forces))


@pytest.mark.slow
async def test_contact_lift_takes_the_coin_off_the_table(gripper: GripperFactory) -> None:
    """Once the arm has lifted 30 mm: the coin is off the table, between the pads, which
    still press on it, and the gripper holds."""
    async with gripper(scene_after_homing("coin_table", 3.0)) as rig:
        lift = await lift_the_coin(rig)
    assert lift.result.grasped, lift.result.detail
    assert lift.lifted.state is State.HOLDING
    (coin,) = lift.truth.objects
    assert coin.y_m < COIN_ON_TABLE_Y_M - 0.020  # lifted with the palm, not left on the table
    assert "table" not in lift.truth.touching("coin")
    assert touched_phalanges(lift.truth, "coin") == {"left.KHI", "right.KHI"}


@pytest.mark.slow
async def test_contact_lift_holds_the_coin_with_the_requested_force(
    gripper: GripperFactory,
) -> None:
    """The pad force over the last 10 mm of the lift, fingertips long off the table and the
    springs on their stoppers: at every status within the issue's 15 % of the requested 3 N."""
    async with gripper(scene_after_homing("coin_table", 3.0)) as rig:
        lift = await lift_the_coin(rig)
    assert lift.pad_forces_n, "no status while the arm lifted from 20 to 30 mm"
    low, high = min(lift.pad_forces_n), max(lift.pad_forces_n)
    assert low >= FORCE_N * (1 - FORCE_TOLERANCE) and high <= FORCE_N * (1 + FORCE_TOLERANCE), (
        f"pad force {low:.2f}-{high:.2f} N, median {statistics.median(lift.pad_forces_n):.2f} "
        f"N, for {FORCE_N} N"
    )
