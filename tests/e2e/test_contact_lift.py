"""Contact-lift of a coin from the table (Fig. 20b), end to end against the truth."""

from __future__ import annotations

import pytest

from controller.state_machine import State
from tests.e2e.conftest import GripperFactory, scene_after_homing
from tests.e2e.forces import touched_phalanges


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "controller/grasps/contact_lift.py ContactLift never lifts the coin (4 of 4 runs): the "
    "pinch squeezes 49 N for 3 N or closes past the coin; 'springs back on their stoppers' "
    "ends the lift on any stall after 0.3 deg of closing (theta4 still 53 deg, the arm not "
    "yet moving); then lost"))
async def test_contact_lift_takes_the_coin_off_the_table(gripper: GripperFactory) -> None:
    """coin_table (Fig. 20b): the arm starts its 30 mm lift at 10 mm/s once the pinch is done
    (it took 4.4-5.5 s of plant time after homing; the lift starts 9.0 s after power-on), and
    `contact_lift` is told that speed. Compared with the truth once the arm has lifted: the
    coin is off the table, between the pads, which still press on it."""
    async with gripper(scene_after_homing("coin_table", 4.0)) as rig:
        await rig.gripper.home()
        result = await rig.gripper.contact_lift(0.010, 3.0)
        lifted = await rig.wait_status(lambda s: rig.truth().palm_offset_m <= -0.0299)
        truth = rig.truth()
    assert result.grasped, result.detail
    assert lifted.state is State.HOLDING
    (coin,) = truth.objects
    assert coin.y_m < 0.149125 - 0.020  # lifted with the palm (30 mm), not left on the table
    assert "table" not in truth.touching("coin")
    assert touched_phalanges(truth, "coin") == {"left.KHI", "right.KHI"}
