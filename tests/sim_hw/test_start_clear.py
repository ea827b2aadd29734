"""A vine grown through the folded arm, or against it, is refused before anything moves: the robot would stand inside
the vine, and its first move is planned before any camera has seen it."""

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


def test_a_cane_against_the_folded_arm_is_refused_with_its_distance() -> None:
    sim = SimConfig()
    sim.procedural.regions_per_side = (2, 3)
    sim.seed = 13  # a cane hangs 4 mm under the folded camera: the first move met it unseen
    with pytest.raises(VineError, match=r"procedural:13: organ 28 \(cane\).points: passes 4 mm from the arm where it "
                                        r"starts \(folded: d405_body\), closer than 20 mm"):
        build_sim(sim)
    sim.seed = 7  # 40 mm off: it runs
    built = build_sim(sim)
    gap, body, organ = built.world.wood_clearance(built.arm.q)
    assert 0.03 < gap < 0.05 and body is not None and organ is not None and organ.startswith("organ:")
