"""ApplyRules and ApplyFollowUp ticked alone against the fake with a scripted rules stage: what its outcome becomes
on the blackboard and in the mission record, one test per status and branch they document."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.actions.apply_follow_up import ApplyFollowUp
from behaviours.actions.apply_rules import ApplyRules
from behaviours.record import CutRecord, RegionRecord
from perception.regions import RegionTarget
from perception.rules_stage import RulesOutcome
from tests.behaviours import leaf_helpers as lh
from tests.mission_helpers import rule_cut


class Scripted:
    """A rules stage that answers each call with the next outcome (or raises it, when it is an exception)."""

    def __init__(self, *outcomes) -> None:
        self.outcomes, self.calls = list(outcomes), []

    def __call__(self, fusion, region, regions, views=None) -> RulesOutcome:
        self.calls.append(region.id)
        out = self.outcomes.pop(0)
        if isinstance(out, Exception):
            raise out
        return out


@pytest.fixture()
def fake(make_fake):
    """``fake(rules, **mission)``: a small mission on the fake with ``rules`` as its rules stage, and region 1
    current, the only one in REGIONS and the record."""

    def make(rules: Scripted, **mission):
        runner, _ = make_fake(rules=rules, **mission)
        region = RegionTarget(1, "spur", np.array([0.5, 0.0, 0.3]), np.array([0.5, 0.0, 0.35]), 1.0, [])
        runner.bb.set(keys.REGION, region)
        runner.bb.set(keys.REGIONS, [region])
        runner.bb.get(keys.RECORD).regions.append(RegionRecord(1, "spur", region.origin))
        return runner

    return make


def _cuts(n: int = 2):
    return [rule_cut(f"1.1.{i + 1}", [0.5, 0.02 * i, 0.4], [0.0, 0.0, 1.0]) for i in range(n)]


def _apply(runner, second_look: bool = False) -> Status:
    return lh.tick_until_done(lh.leaf(ApplyRules("ApplyRules", second_look=second_look), runner), limit=1000)


def test_the_rules_cuts_become_the_regions_cuts_in_order(fake) -> None:
    cuts = _cuts()
    runner = fake(Scripted(RulesOutcome("spur cut", cuts)))
    runner.bb.set(keys.CUT_ATTEMPT, 3)
    assert _apply(runner) == Status.SUCCESS
    on_bb = runner.bb.get(keys.CUTS)
    rec = runner.bb.get(keys.RECORD).region(1)
    assert [c.cut for c in on_bb] == cuts and all(a.cut is b for a, b in zip(on_bb, cuts, strict=True))
    assert rec.decision == "spur cut" and rec.cuts == on_bb and rec.status == "pending"
    assert runner.bb.get(keys.CUT_ATTEMPT) == 0


def test_a_region_with_no_valid_cut_is_recorded_as_such(fake) -> None:
    runner = fake(Scripted(RulesOutcome("clean cut")))
    assert _apply(runner) == Status.SUCCESS
    rec = runner.bb.get(keys.RECORD).region(1)
    assert runner.bb.get(keys.CUTS) == [] and (rec.status, rec.reason) == ("no_cut", "no valid cut")


def test_a_duplicate_region_is_recorded_and_left(fake) -> None:
    runner = fake(Scripted(RulesOutcome("duplicate")))
    assert _apply(runner) == Status.SUCCESS
    assert runner.bb.get(keys.RECORD).region(1).status == "duplicate"


def test_a_region_tried_again_keeps_the_cuts_it_made(fake) -> None:
    first, again = _cuts(2), _cuts(1)
    runner = fake(Scripted(RulesOutcome("spur cut", again)))
    rec = runner.bb.get(keys.RECORD).region(1)
    made, missed = CutRecord(first[0], status="executed"), CutRecord(first[1], status="missed")
    rec.cuts = [made, missed]
    assert _apply(runner) == Status.SUCCESS
    assert rec.cuts[0] is made and [c.cut for c in rec.cuts[1:]] == again
    assert [c.cut for c in runner.bb.get(keys.CUTS)] == again


def test_a_failing_rules_stage_fails_with_no_valid_cut(fake) -> None:
    runner = fake(Scripted(ValueError("no cordon in the cloud")))
    runner.bb.set(keys.FOLLOW_UP, np.zeros(3))
    assert _apply(runner) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.NO_VALID_CUT
    assert runner.bb.get(keys.FOLLOW_UP) is None and runner.bb.get(keys.SECOND_LOOK) is None


def test_follow_up_and_second_look_are_asked_only_when_configured_and_with_cuts(fake) -> None:
    ask = {"follow_up": np.array([0.5, 0.0, 0.5]), "second_look": 1.5}
    for mission, cuts, want in [({}, _cuts(), (True, 1.5)),
                                ({}, [], (False, None)),
                                ({"follow_up_scans": False, "second_look_scans": False}, _cuts(), (False, None))]:
        runner = fake(Scripted(RulesOutcome("spur cut", cuts, **ask)), **mission)
        assert _apply(runner) == Status.SUCCESS
        assert (runner.bb.get(keys.FOLLOW_UP) is not None, runner.bb.get(keys.SECOND_LOOK)) == want, mission


def test_the_second_look_replans_once_and_says_what_changed(fake) -> None:
    runner = fake(Scripted(RulesOutcome("spur cut", _cuts(1), second_look=1.5),
                                 RulesOutcome("spur cut", _cuts(2), second_look=1.5)))
    assert _apply(runner) == Status.SUCCESS and runner.bb.get(keys.SECOND_LOOK) == 1.5
    assert _apply(runner, second_look=True) == Status.SUCCESS
    rec = runner.bb.get(keys.RECORD).region(1)
    assert runner.bb.get(keys.SECOND_LOOK) is None and len(runner.bb.get(keys.CUTS)) == 2
    assert rec.second_look == "second look made: spur cut with 1 cuts before, spur cut with 2 after"


def test_regions_the_scan_found_join_the_loop_within_reach_and_limit(fake) -> None:
    near, far = np.array([0.45, 0.1, 0.3]), np.array([3.0, 0.0, 0.3])
    runner = fake(Scripted(RulesOutcome("spur cut", _cuts(1), discovered=[("spur", near), ("spur", far),
                                                                              ("arm", near + 0.1), ("spur", near - 0.1)])),
                        max_found_regions=2)
    assert _apply(runner) == Status.SUCCESS
    regions = runner.bb.get(keys.REGIONS)
    record = runner.bb.get(keys.RECORD)
    assert [r.id for r in regions] == [1, 2, 3] and np.allclose(regions[1].origin, near)
    assert regions[2].class_name == "arm" and [r.found for r in record.regions] == [False, True, True]


# ---------------------------------------------------------------------------------------------- ApplyFollowUp
def test_the_follow_up_replaces_the_cuts_and_says_what_it_changed(fake) -> None:
    rules = Scripted()
    rules.follow_up_of = lambda fusion, region: RulesOutcome("spur cut", _cuts(1), note="1.1.1 moved 2 cm up")
    runner = fake(rules)
    rec = runner.bb.get(keys.RECORD).region(1)
    rec.cuts = [CutRecord(c) for c in _cuts(2)]
    runner.bb.set(keys.FOLLOW_UP, np.array([0.5, 0.0, 0.5]))
    runner.bb.set(keys.CUT_ATTEMPT, 2)
    leaf = lh.leaf(ApplyFollowUp("ApplyFollowUp"), runner)
    assert lh.tick_until_done(leaf, limit=1000) == Status.SUCCESS
    assert [c.designation for c in rec.cuts] == ["1.1.1"] and rec.cuts == runner.bb.get(keys.CUTS)
    assert rec.follow_up == "1.1.1 moved 2 cm up" and runner.bb.get(keys.FOLLOW_UP) is None
    assert runner.bb.get(keys.CUT_ATTEMPT) == 0


def test_a_follow_up_the_rules_cannot_read_keeps_the_first_plan(fake) -> None:
    rules = Scripted()

    def unreadable(fusion, region):
        raise ValueError("region 1 not in the follow-up's cloud")

    rules.follow_up_of = unreadable
    runner = fake(rules)
    first = [CutRecord(c) for c in _cuts(2)]
    runner.bb.get(keys.RECORD).region(1).cuts = list(first)
    runner.bb.set(keys.CUTS, list(first))
    runner.bb.set(keys.FOLLOW_UP, np.array([0.5, 0.0, 0.5]))
    assert lh.tick_until_done(lh.leaf(ApplyFollowUp("ApplyFollowUp"), runner), limit=1000) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.NO_VALID_CUT and runner.bb.get(keys.CUTS) == first
    assert runner.bb.get(keys.RECORD).region(1).cuts == first and runner.bb.get(keys.FOLLOW_UP) is None
