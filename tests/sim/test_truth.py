"""Reading the truth: the force between two parts, whichever of them a contact names first."""

from __future__ import annotations

import pytest

from sim.truth import ContactTruth, Truth


def truth(*contacts: ContactTruth) -> Truth:
    return Truth(0.0, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0), contacts, (), (0.0, 0.0, 0.0),
                 (25.0, 25.0, 25.0), 12.0)  # fmt: skip


def test_the_force_between_two_parts_sums_their_contacts_from_either_side() -> None:
    t = truth(
        ContactTruth("right.KHI", "coin", (0.0, 0.0), (-3.0, 0.5)),
        ContactTruth("coin", "right.KHI", (0.0, 0.001), (1.0, 0.5)),  # seen from the coin
        ContactTruth("left.KHI", "coin", (0.0, 0.0), (3.0, 0.0)),  # another pair: left out
    )
    assert t.force_between("right.KHI", "coin") == pytest.approx((-4.0, 0.0))
    assert t.force_between("coin", "right.KHI") == pytest.approx((4.0, 0.0))
    assert t.force_between("right.KHI", "table") == (0.0, 0.0)
