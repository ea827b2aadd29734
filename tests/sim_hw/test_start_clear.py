"""A vine grown through the folded arm is refused before anything moves: the robot would stand inside the vine."""

from __future__ import annotations

import pytest

from sim_hw.config import SimConfig
from sim_hw.sim import build_sim
from sim_hw.vine import VineError


def test_a_vine_through_the_folded_arm_is_refused_and_its_neighbours_are_not() -> None:
    sim = SimConfig()
    sim.procedural.regions_per_side = (2, 3)  # the campaign's small vines: seed 40 grows a cane through the fold
    sim.seed = 40
    with pytest.raises(VineError, match=r"procedural:40: organ 31 \(cane\).points: passes through the arm where it "
                                        r"starts \(folded: shears_"):
        build_sim(sim)
    sim.seed = 41
    assert build_sim(sim).world.contacts(build_sim(sim).arm.q) == []
