"""The leaves of one cut, each ticked alone against the fake: PlanCut, CloseShears / OpenShears, RecordCut, DeferCut
and NextCutAttempt, one test per status they document."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.actions.defer_cut import DeferCut
from behaviours.actions.next_cut_attempt import NextCutAttempt
from behaviours.actions.operate_shears import CloseShears, OpenShears
from behaviours.actions.plan_cut import PlanCut
from behaviours.actions.record_cut import RecordCut
from behaviours.record import CutRecord, RegionRecord
from core.cut import Cut
from hardware.interfaces import ShearsState
from perception.regions import RegionTarget
from planning.scene import PerceivedScene
from planning.tasks import MotionPlanner, observing_tasks
from planning.types import FailureReason, PlanResult
from sim_hw.expected_cuts import expected_regions
from tests.behaviours import leaf_helpers as lh


@pytest.fixture()
def fake(make_fake):
    """A small mission's hardware and services on the fake, its blackboard initialised, and its simulator."""
    return make_fake()


def _region(runner, *cuts: CutRecord) -> RegionRecord:
    """Region 1 of the record, current on the blackboard, with ``cuts`` to make."""
    rec = RegionRecord(1, "spur", np.zeros(3), cuts=list(cuts))
    runner.bb.get(keys.RECORD).regions.append(rec)
    runner.bb.set(keys.REGION, RegionTarget(1, "spur", np.zeros(3), np.array([0.0, 0.0, 0.05]), 1.0, []))
    runner.bb.set(keys.CUTS, list(cuts))
    return rec


def _true_cut(sim) -> Cut:
    """The expert's first cut on the simulated vine (base_link), with a window to slide in."""
    region = next(r for r in expected_regions(sim.vine, sim.world.T_world_base) if r.plans[0].cuts)
    c = region.plans[0].cuts[0]
    return Cut(c.point, c.axis, c.designation, window=(-0.01, 0.01), kind=c.kind, role=c.role, organ=c.organ,
               organ_class=c.organ_class)


def _step(runner, leaf) -> Status:
    """Tick ``leaf``, the simulated clock moving 10 ms after each tick, until it is done."""
    return lh.run(runner, leaf, dt=0.01, limit=200)


def _two_cuts(runner) -> tuple[CutRecord, CutRecord]:
    """Region 1 with two cuts to make, the first current."""
    first, later = (CutRecord(Cut(np.array([0.4, 0.0, 0.6 + 0.05 * k]), np.array([0.0, 0.0, 1.0]), f"1.1.{k + 1}"))
                    for k in range(2))
    _region(runner, first, later)
    runner.bb.set(keys.CUT, first)
    return first, later


# ---------------------------------------------------------------------------------------------- PlanCut
def test_plan_cut_hands_the_rules_cut_itself_to_the_planner_and_sets_where_the_blades_close(fake) -> None:
    runner, sim = fake
    cut = _true_cut(sim)
    record = CutRecord(cut)
    _region(runner, record)
    runner.bb.set(keys.CUT, record)
    seen = []
    with observing_tasks(lambda task, planner, call, result: seen.append((task, call["target"]))):
        assert lh.tick_until_done(lh.leaf(PlanCut("PlanCut"), runner)) == Status.SUCCESS
    assert [(task, target is cut) for task, target in seen] == [("plan_to_cut", True)]  # one type, not a copy
    plan = runner.bb.get(keys.PLAN)
    assert plan.ok and cut.closes_at is not None and record.planner == plan.planner
    assert np.allclose(cut.closes_at, plan.info["cut_point"])
    off = float((cut.closes_at - cut.point) @ cut.unit_axis())
    assert off == pytest.approx(record.slid_m, abs=1e-12) and cut.window[0] <= off <= cut.window[1]
    assert np.allclose(cut.closes_at, cut.point + off * cut.unit_axis(), atol=1e-9)  # on its organ's axis


@pytest.mark.parametrize("reason", [FailureReason.IK, FailureReason.COLLISION])
def test_plan_cut_fails_with_the_planners_reason_and_records_it_on_the_cut(fake, monkeypatch, reason) -> None:
    runner, sim = fake
    record = CutRecord(_true_cut(sim))
    _region(runner, record)
    runner.bb.set(keys.CUT, record)
    monkeypatch.setattr(MotionPlanner, "plan_to_cut",
                        lambda self, *a, **k: PlanResult(reason=reason, message="no pose, stub"))
    assert lh.tick_until_done(lh.leaf(PlanCut("PlanCut"), runner)) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == f"plan_failed:{reason.value}"
    assert record.reason == f"{reason.value}: no pose, stub" and record.cut.closes_at is None


# ---------------------------------------------------------------------------------------------- the shears
def test_close_shears_succeeds_when_the_blades_closed_and_open_shears_opens_them(fake) -> None:
    runner, sim = fake
    close = lh.leaf(CloseShears(), runner)
    close.tick_once()
    assert close.status == Status.RUNNING and sim.shears.state() == ShearsState.CLOSING
    assert _step(runner, close) == Status.SUCCESS and sim.shears.state() == ShearsState.CLOSED
    assert _step(runner, lh.leaf(OpenShears(), runner)) == Status.SUCCESS and sim.shears.state() == ShearsState.OPEN
    already = lh.leaf(OpenShears(), runner)
    already.tick_once()
    assert already.status == Status.SUCCESS and already.feedback_message == "open"  # at once: nothing to do


def test_close_shears_fails_with_shears_jammed_on_a_jam_and_shears_fault_when_they_cannot_close(make_fake) -> None:
    runner, sim = make_fake(["shears_jam@p=1.0"])
    assert _step(runner, lh.leaf(CloseShears(), runner)) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.SHEARS_JAMMED
    again = lh.leaf(CloseShears(), runner)  # jammed shears only open
    assert _step(runner, again) == Status.FAILURE and runner.bb.get(keys.ERROR) == keys.SHEARS_FAULT
    assert "open them first" in again.feedback_message
    assert _step(runner, lh.leaf(OpenShears(), runner)) == Status.SUCCESS and sim.shears.state() == ShearsState.OPEN


def test_close_shears_preempted_while_closing_opens_the_blades_before_they_cut(fake) -> None:
    """RUNNING -> INVALID (a stop above it): the blades open at once, and a later open waits on that opening."""
    runner, sim = fake
    close = lh.leaf(CloseShears(), runner)
    close.tick_once()
    runner.advance(0.1)
    close.tick_once()
    assert close.status == Status.RUNNING and sim.shears.state() == ShearsState.CLOSING
    close.stop(Status.INVALID)
    assert sim.shears.state() == ShearsState.OPENING
    opening = sim.shears.open()
    assert opening is sim.shears.open()  # asked again while opening: the same opening, not a restarted one
    safe_open = lh.leaf(OpenShears(), runner)
    assert _step(runner, safe_open) == Status.SUCCESS and sim.shears.state() == ShearsState.OPEN
    assert sim.world.cuts == [] and sim.shears.closes == 1  # the close never finished: nothing was cut


def test_shears_that_finished_are_not_opened_by_their_leaf_being_reset(fake) -> None:
    runner, sim = fake
    close = lh.leaf(CloseShears(), runner)
    assert _step(runner, close) == Status.SUCCESS
    close.stop(Status.INVALID)  # the tree resetting a finished leaf
    assert sim.shears.state() == ShearsState.CLOSED


# ---------------------------------------------------------------------------------------------- recording
def test_record_cut_executed_forgets_the_wood_where_the_blades_closed(fake, monkeypatch) -> None:
    runner, sim = fake
    cut = Cut(np.array([0.4, 0.0, 0.6]), np.array([0.0, 0.0, 2.0]), "1.1.1", window=(-0.01, 0.01),
              removes=np.zeros((3, 3)), keeps=np.ones((2, 3)), closes_at=np.array([0.4, 0.0, 0.605]))
    record = CutRecord(cut)
    _region(runner, record)
    runner.bb.set(keys.CUT, record)
    runner.bb.set(keys.CUT_ATTEMPT, 2)
    forgot = []
    monkeypatch.setattr(PerceivedScene, "forget_cut",
                        lambda self, at, axis, removes, keeps, **kw: forgot.append((at, axis, removes, keeps)) or 0)
    assert lh.tick_until_done(lh.leaf(RecordCut("CutDone", "executed"), runner)) == Status.SUCCESS
    ((at, axis, removes, keeps),) = forgot
    assert at is cut.closes_at and np.allclose(axis, [0.0, 0.0, 1.0]) and removes is cut.removes and keeps is cut.keeps
    assert record.status == "executed" and runner.bb.get(keys.CUT_ATTEMPT) == 0


def test_record_cut_missed_names_the_failure_that_ended_its_recoveries(fake) -> None:
    runner, sim = fake
    record = CutRecord(Cut(np.array([0.4, 0.0, 0.6]), np.array([0.0, 0.0, 1.0]), "1.1.1"),
                       reason="collision: no collision-free pose for cut 1.1.1")
    _region(runner, record)
    runner.bb.set(keys.CUT, record)
    runner.bb.set(keys.LAST_FAILURE, {"step": "PlanCut", "code": "plan_failed:collision", "region": 1,
                                      "message": "cut 1.1.1: collision: no collision-free pose for cut 1.1.1"})
    assert lh.tick_until_done(lh.leaf(RecordCut("CutMissed", "missed"), runner)) == Status.SUCCESS
    assert record.status == "missed"
    assert record.reason == "plan_failed:collision: no collision-free pose for cut 1.1.1"  # the kind said once
    jam = CutRecord(Cut(np.array([0.4, 0.0, 0.6]), np.array([0.0, 0.0, 1.0]), "1.1.2"))
    runner.bb.set(keys.CUT, jam)
    runner.bb.set(keys.LAST_FAILURE, {"step": "CloseShears", "code": "shears_jammed", "region": 1, "message": "jammed"})
    assert lh.tick_until_done(lh.leaf(RecordCut("CutMissed", "missed"), runner)) == Status.SUCCESS
    assert jam.reason == "shears_jammed: jammed"


def test_defer_cut_puts_a_blocked_cut_after_the_regions_later_ones_once(fake) -> None:
    runner, sim = fake
    first, later = _two_cuts(runner)
    leaf = lh.leaf(DeferCut("DeferCut"), runner)
    assert lh.tick_until_done(leaf) == Status.SUCCESS
    assert [c.designation for c in runner.bb.get(keys.CUTS)] == ["1.1.1", "1.1.2", "1.1.1"]
    assert first.status == "deferred" and first.deferred and "defer_blocked_cut" in first.recoveries
    assert lh.tick_until_done(lh.leaf(DeferCut("DeferCut"), runner)) == Status.FAILURE  # once only
    runner.bb.set(keys.CUT, later)
    later.status = "planned"
    first.status = "executed"
    assert lh.tick_until_done(lh.leaf(DeferCut("DeferCut"), runner)) == Status.FAILURE  # no later cut to wait for


def test_defer_cut_fails_when_the_mission_does_not_defer_blocked_cuts(fake) -> None:
    runner, sim = fake
    first, later = _two_cuts(runner)
    runner.services.mission.defer_blocked_cuts = False
    assert lh.tick_until_done(lh.leaf(DeferCut("DeferCut"), runner)) == Status.FAILURE
    assert [c.designation for c in runner.bb.get(keys.CUTS)] == ["1.1.1", "1.1.2"] and not first.deferred


def test_next_cut_attempt_counts_the_attempts_and_fails_past_the_last(fake) -> None:
    runner, sim = fake
    record = CutRecord(Cut(np.array([0.4, 0.0, 0.6]), np.array([0.0, 0.0, 1.0]), "1.1.1"))
    _region(runner, record)
    runner.bb.set(keys.CUT, record)
    runner.bb.set(keys.CUT_ATTEMPT, 0)
    runner.services.mission.max_plan_attempts = 3
    statuses = [lh.tick_until_done(lh.leaf(NextCutAttempt("NextPose"), runner)) for _ in range(3)]
    assert statuses == [Status.SUCCESS, Status.SUCCESS, Status.FAILURE] and runner.bb.get(keys.CUT_ATTEMPT) == 2
    assert record.recoveries == ["next_cut_pose", "sampling_planner"]
    assert runner.bb.get(keys.ERROR) == keys.PLAN_FAILED

