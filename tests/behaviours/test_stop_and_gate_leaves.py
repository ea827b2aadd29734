"""The safe stop's leaves, the mission's end, the rescan recovery and the gates, each ticked alone against the fake:
StopArm, WaitUntilArmReady, WaitWhilePaused, LatchStop, NoteRecovery, EndMission, WidenScan, IsEngaged and IsSet,
one test per status they document."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.actions.end_mission import EndMission
from behaviours.actions.latch_stop import LatchStop
from behaviours.actions.note_recovery import NoteRecovery
from behaviours.actions.stop_arm import StopArm
from behaviours.actions.wait_for_arm import WaitUntilArmReady
from behaviours.actions.wait_while_paused import WaitWhilePaused
from behaviours.actions.widen_scan import WidenScan
from behaviours.conditions.is_engaged import IsEngaged
from behaviours.conditions.is_set import IsSet
from behaviours.record import CutRecord, RegionRecord
from core.cut import Cut
from hardware.interfaces import MotionStatus
from perception.regions import RegionTarget
from planning.timing import ptp_trajectory
from tests.behaviours import leaf_helpers as lh


def _events(runner) -> list[str]:
    """The kinds of the events the runner's mission emits from now on."""
    kinds: list[str] = []
    runner.services.log.tap(lambda kind, t, data: kinds.append(kind))
    return kinds


@pytest.fixture()
def fake(make_fake):
    runner, sim = make_fake()
    return runner, sim, _events(runner)


def _run(runner, leaf, dt: float = 0.01) -> tuple[Status, int]:
    return lh.run_counting(runner, leaf, dt, limit=10_000)


def _region(runner, status: str = "pending", *cuts: CutRecord) -> RegionRecord:
    rec = RegionRecord(1, "spur", np.zeros(3), status=status, cuts=list(cuts))
    runner.bb.get(keys.RECORD).regions.append(rec)
    runner.bb.set(keys.REGION, RegionTarget(1, "spur", np.zeros(3), np.array([0.0, 0.0, 0.05]), 1.0, []))
    return rec


def _cut(status: str, reason: str = "") -> CutRecord:
    rec = CutRecord(Cut(np.zeros(3), np.array([0.0, 0.0, 1.0]), "c1"))
    rec.status, rec.reason = status, reason
    return rec


# ---------------------------------------------------------------------------------------------- StopArm
def test_stop_arm_runs_while_the_arm_decelerates_and_succeeds_at_rest(fake) -> None:
    runner, sim, _ = fake
    motion = sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("detect")))
    runner.advance(0.4)  # under way
    assert np.max(np.abs(sim.arm.joint_state().qd)) > 1e-3
    status, running = _run(runner, lh.leaf(StopArm("StopArm"), runner))
    assert status == Status.SUCCESS and running > 0
    assert np.all(sim.arm.joint_state().qd == 0) and motion.status() == MotionStatus.CANCELLED
    assert not np.allclose(sim.arm.q, sim.robot.named("detect"), atol=1e-3)  # stopped short, not finished


def test_stop_arm_at_rest_succeeds_at_once(fake) -> None:
    runner, _, _ = fake
    assert _run(runner, lh.leaf(StopArm("StopArm"), runner)) == (Status.SUCCESS, 0)


# ---------------------------------------------------------------------------------------------- WaitUntilArmReady
def test_wait_for_arm_succeeds_at_once_when_it_was_never_stopped(fake) -> None:
    runner, _, events = fake
    assert _run(runner, lh.leaf(WaitUntilArmReady("WaitForArm"), runner)) == (Status.SUCCESS, 0)
    assert "waiting_for_arm" not in events


def test_wait_for_arm_runs_while_the_estop_holds_and_succeeds_once_it_is_cleared(make_fake) -> None:
    runner, sim = make_fake(["estop@t=0.01,clear=0.5"])
    events = _events(runner)
    runner.advance(0.05)
    assert sim.arm.health().estop
    leaf = lh.leaf(WaitUntilArmReady("WaitForArm"), runner)
    status, running = _run(runner, leaf, dt=0.05)
    assert status == Status.SUCCESS and 5 <= running <= 12  # held about 0.45 s of robot time
    assert events.index("waiting_for_arm") < events.index("arm_cleared")


def test_wait_for_arm_fails_when_the_estop_is_not_cleared_in_time(make_fake) -> None:
    runner, sim = make_fake(["estop@t=0.01"])
    runner.advance(0.05)
    limit = runner.services.mission.estop_wait_s
    leaf = lh.leaf(WaitUntilArmReady("WaitForArm"), runner)
    t0 = sim.clock.now()
    assert _run(runner, leaf, dt=1.0)[0] == Status.FAILURE
    assert sim.clock.now() - t0 == pytest.approx(limit, abs=1.01)
    assert "e-stop not cleared" in leaf.feedback_message and sim.arm.health().estop


# ---------------------------------------------------------------------------------------------- WaitWhilePaused
def test_wait_while_paused_runs_while_paused_and_succeeds_once_resumed(fake) -> None:
    runner, _, _ = fake
    leaf = lh.leaf(WaitWhilePaused("WaitWhilePaused"), runner)
    runner.bb.set(keys.PAUSED, True)
    for _ in range(3):
        leaf.tick_once()
        assert leaf.status == Status.RUNNING and "paused" in leaf.feedback_message
    runner.bb.set(keys.PAUSED, False)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS


# ---------------------------------------------------------------------------------------------- LatchStop
def test_latch_stop_keeps_a_stop_already_set(fake) -> None:
    runner, _, events = fake
    stop = {"outcome": "stopped", "reason": "operator stop"}
    runner.bb.set(keys.STOP, stop)
    leaf = lh.leaf(LatchStop("LatchStop"), runner)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and runner.bb.get(keys.STOP) == stop and "safe_stop" in events


def test_latch_stop_names_the_step_that_failed_when_nothing_set_stop(fake) -> None:
    runner, _, _ = fake
    runner.bb.set(keys.LAST_FAILURE, {"step": "ExecuteToCut", "code": "exec_aborted", "message": "injected abort"})
    leaf = lh.leaf(LatchStop("LatchStop"), runner)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    assert runner.bb.get(keys.STOP) == {
        "outcome": "aborted", "reason": "a mission step failed (ExecuteToCut: exec_aborted: injected abort)"}
    assert runner.bb.get(keys.RECORD).last_failure == "ExecuteToCut: exec_aborted: injected abort"


def test_latch_stop_names_the_estop(make_fake) -> None:
    runner, _ = make_fake(["estop@t=0.01"])
    runner.advance(0.05)
    leaf = lh.leaf(LatchStop("LatchStop"), runner)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and runner.bb.get(keys.STOP) == {"outcome": "aborted", "reason": "e-stop"}


# ---------------------------------------------------------------------------------------------- NoteRecovery
def test_note_recovery_counts_it_in_the_mission_region_and_cut_records(fake) -> None:
    runner, _, events = fake
    cut = _cut("planned")
    region = _region(runner, "pending", cut)
    runner.bb.set(keys.CUT, cut)
    leaf = lh.leaf(NoteRecovery("NoteReplan", "replan_joint"), runner)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    assert runner.bb.get(keys.RECORD).recoveries["replan_joint"] == 1
    assert region.recoveries == ["replan_joint"] and cut.recoveries == ["replan_joint"] and "recovery" in events


# ---------------------------------------------------------------------------------------------- EndMission
def test_end_mission_completed_when_every_region_and_cut_is_done(fake) -> None:
    runner, _, _ = fake
    _region(runner, "done", _cut("executed"))
    leaf = lh.leaf(EndMission("EndMission", "completed"), runner)
    leaf.tick_once()
    rec = runner.bb.get(keys.RECORD)
    assert leaf.status == Status.SUCCESS and (rec.outcome, rec.reason) == ("completed", "")


def test_end_mission_completed_with_misses_names_them(fake) -> None:
    runner, _, _ = fake
    _region(runner, "done", _cut("executed"), _cut("missed", "shears_jammed: jammed"))
    leaf = lh.leaf(EndMission("EndMission", "completed"), runner)
    leaf.tick_once()
    rec = runner.bb.get(keys.RECORD)
    assert leaf.status == Status.SUCCESS
    assert (rec.outcome, rec.reason) == ("completed_with_misses", "1 of 2 cuts missed (1 shears_jammed)")


def test_end_mission_with_no_region_found_is_a_miss(fake) -> None:
    runner, _, _ = fake
    leaf = lh.leaf(EndMission("EndMission", "completed"), runner)
    leaf.tick_once()
    rec = runner.bb.get(keys.RECORD)
    assert (rec.outcome, rec.reason) == ("completed_with_misses", "no pruning region was found")


def test_end_mission_stopped_fails_with_the_stops_outcome(fake) -> None:
    runner, _, events = fake
    runner.bb.set(keys.STOP, {"outcome": "aborted", "reason": "e-stop"})
    leaf = lh.leaf(EndMission("EndMission", "stopped"), runner)
    leaf.tick_once()
    rec = runner.bb.get(keys.RECORD)
    assert leaf.status == Status.FAILURE and (rec.outcome, rec.reason) == ("aborted", "e-stop")
    assert "mission_aborted" in events


def test_end_mission_names_a_bad_outcome() -> None:
    with pytest.raises(ValueError, match="EndMission outcome: expected completed or stopped, got 'done'"):
        EndMission("EndMission", "done")


# ---------------------------------------------------------------------------------------------- WidenScan
def test_widen_scan_widens_until_no_rescan_is_left(fake) -> None:
    runner, _, _ = fake
    cfg = runner.services.mission
    region = _region(runner)
    leaf = lh.leaf(WidenScan("WidenScan"), runner)
    for n in range(1, cfg.max_rescans + 1):
        leaf.tick_once()
        assert leaf.status == Status.SUCCESS
        assert runner.bb.get(keys.SCAN_SCALE) == pytest.approx(cfg.rescan_scale ** n)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE and runner.bb.get(keys.ERROR) == keys.TOO_FEW_VIEWS
    assert runner.bb.get(keys.SCAN_SCALE) == pytest.approx(cfg.rescan_scale ** cfg.max_rescans)
    assert region.recoveries == ["rescan_wider"] * cfg.max_rescans


# ---------------------------------------------------------------------------------------------- gates
def test_is_engaged_follows_engaged(fake) -> None:
    runner, _, _ = fake
    leaf = lh.leaf(IsEngaged("Engaged?"), runner)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    runner.bb.set(keys.ENGAGED, np.zeros((1, 3)))
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS


def test_is_set_follows_its_key(fake) -> None:
    runner, _, _ = fake
    leaf = lh.leaf(IsSet("FollowUp?", keys.FOLLOW_UP), runner)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE and leaf.feedback_message == f"{keys.FOLLOW_UP} unset"
    runner.bb.set(keys.FOLLOW_UP, {"region": 1})
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS and leaf.feedback_message == f"{keys.FOLLOW_UP} set"
