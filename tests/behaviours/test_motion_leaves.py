"""The leaves that plan and move the arm, each ticked alone against the fake: ExecuteTrajectory, PlanScan and
PlanRetreat, one test per status they document."""

from __future__ import annotations

import numpy as np
import pytest
from py_trees.common import Status

from behaviours import keys
from behaviours.actions.execute_trajectory import ExecuteTrajectory
from behaviours.actions.plan_move import PlanMove
from behaviours.actions.plan_retreat import PlanRetreat
from behaviours.actions.plan_scan import PlanScan
from hardware.interfaces import MotionStatus
from perception.regions import RegionTarget
from planning.tasks import MotionPlanner
from planning.types import FailureReason, PlanResult
from tests.behaviours import leaf_helpers as lh


@pytest.fixture()
def fake(make_fake):
    return make_fake()


def _plan_to_detect(runner) -> PlanResult:
    assert lh.tick_until_done(lh.leaf(PlanMove("PlanToDetect", "detect"), runner)) == Status.SUCCESS
    return runner.bb.get(keys.PLAN)


# ---------------------------------------------------------------------------------------------- ExecuteTrajectory
def test_execute_trajectory_runs_while_the_arm_moves_and_succeeds_at_the_end(fake) -> None:
    runner, sim = fake
    plan = _plan_to_detect(runner)
    leaf = lh.leaf(ExecuteTrajectory(), runner)
    leaf.tick_once()
    assert leaf.status == Status.RUNNING and leaf.feedback_message.startswith("moving")
    assert lh.run(runner, leaf) == Status.SUCCESS
    assert np.allclose(sim.arm.q, plan.trajectory.q[-1], atol=1e-6) and runner.bb.get(keys.ENGAGED) is None


def test_execute_trajectory_sets_engaged_as_it_heads_into_the_canopy(fake) -> None:
    runner, _ = fake
    plan = _plan_to_detect(runner)
    into = np.array([[0.5, 0.0, 0.3]])
    plan.info["engaged_after"] = into
    leaf = lh.leaf(ExecuteTrajectory(), runner)
    leaf.tick_once()
    assert runner.bb.get(keys.ENGAGED) is into  # at the start: a stop from here on must back out
    assert lh.run(runner, leaf) == Status.SUCCESS and runner.bb.get(keys.ENGAGED) is into


def test_execute_trajectory_fails_with_exec_aborted_when_the_controller_aborts(make_fake) -> None:
    runner, sim = make_fake(["exec_abort@n=1"])
    _plan_to_detect(runner)
    leaf = lh.leaf(ExecuteTrajectory(), runner)
    assert lh.run(runner, leaf) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.EXEC_ABORTED and leaf.motion.status() == MotionStatus.ABORTED


def test_execute_trajectory_fails_with_hardware_fault_on_an_estop(make_fake) -> None:
    runner, sim = make_fake(["estop@t=0.3"])
    _plan_to_detect(runner)
    leaf = lh.leaf(ExecuteTrajectory(), runner)
    assert lh.run(runner, leaf) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.HARDWARE_FAULT and "e-stop" in leaf.feedback_message
    leaf2 = lh.leaf(ExecuteTrajectory(), runner)  # the arm refuses the next motion while e-stopped
    runner.bb.get(keys.PLAN).trajectory.q[0] = sim.arm.q  # starts where the arm halted
    leaf2.tick_once()
    assert leaf2.status == Status.FAILURE and runner.bb.get(keys.ERROR) == keys.HARDWARE_FAULT


def test_execute_trajectory_without_a_plan_fails_and_moves_nothing(fake) -> None:
    runner, sim = fake
    leaf = lh.leaf(ExecuteTrajectory(), runner)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE and runner.bb.get(keys.ERROR) == keys.PLAN_FAILED
    assert sim.arm.motions == []


def test_execute_trajectory_preempted_cancels_the_motion(fake) -> None:
    runner, sim = fake
    plan = _plan_to_detect(runner)
    leaf = lh.leaf(ExecuteTrajectory(), runner)
    leaf.tick_once()
    runner.advance(0.3)
    leaf.tick_once()
    assert leaf.status == Status.RUNNING
    leaf.stop(Status.INVALID)
    for _ in range(200):
        runner.advance(0.05)
        if leaf.motion.status().done:
            break
    assert leaf.motion.status() == MotionStatus.CANCELLED and np.all(sim.arm.joint_state().qd == 0)
    assert not np.allclose(sim.arm.q, plan.trajectory.q[-1], atol=1e-3)


# ---------------------------------------------------------------------------------------------- PlanScan
def _at_detect(runner) -> RegionTarget:
    """Move the arm to the detect pose (PLAN holds the plan there) and make a region in front of it current."""
    assert lh.run(runner, lh.leaf(ExecuteTrajectory(), runner)) == Status.SUCCESS
    region = RegionTarget(1, "spur", np.zeros(3), np.array([0.55, 0.0, 0.35]), 1.0, [])
    runner.bb.set(keys.REGION, region)
    return region


def test_plan_scan_succeeds_with_a_plan_and_its_capture_times(fake) -> None:
    runner, _ = fake
    _plan_to_detect(runner)
    _at_detect(runner)
    assert lh.tick_until_done(lh.leaf(PlanScan(), runner), limit=10_000) == Status.SUCCESS
    plan, times = runner.bb.get(keys.PLAN), runner.bb.get(keys.CAPTURE_TIMES)
    assert plan.ok and len(times) >= 4 and times == sorted(times) and times[-1] <= plan.trajectory.duration + 1e-9


def test_plan_scan_fails_when_its_follow_up_target_is_unset(fake) -> None:
    runner, _ = fake
    runner.bb.set(keys.REGION, RegionTarget(1, "spur", np.zeros(3), np.array([0.55, 0.0, 0.35]), 1.0, []))
    leaf = lh.leaf(PlanScan("PlanFollowUpScan", target_key=keys.FOLLOW_UP), runner)
    assert lh.tick_until_done(leaf) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == keys.PLAN_FAILED and keys.FOLLOW_UP in leaf.feedback_message


def test_plan_scan_fails_with_the_planners_reason(fake, monkeypatch) -> None:
    runner, _ = fake
    runner.bb.set(keys.REGION, RegionTarget(1, "spur", np.zeros(3), np.array([0.55, 0.0, 0.35]), 1.0, []))
    monkeypatch.setattr(MotionPlanner, "plan_to_scan", lambda self, *a, **k: PlanResult(reason=FailureReason.IK))
    assert lh.tick_until_done(lh.leaf(PlanScan(), runner)) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == "plan_failed:ik"


# ---------------------------------------------------------------------------------------------- PlanRetreat
def test_plan_retreat_succeeds_with_a_plan_that_backs_the_tool_out(fake) -> None:
    runner, sim = fake
    _plan_to_detect(runner)
    _at_detect(runner)
    assert lh.tick_until_done(lh.leaf(PlanRetreat("PlanRetreat"), runner), limit=10_000) == Status.SUCCESS
    plan = runner.bb.get(keys.PLAN)
    tcp = [sim.robot.fk(q, "shears_tcp")[:3, 3] for q in (plan.trajectory.q[0], plan.trajectory.q[-1])]
    assert 0.04 <= float(np.linalg.norm(tcp[1] - tcp[0])) <= 0.16


def test_plan_retreat_fails_with_the_planners_reason(fake, monkeypatch) -> None:
    runner, _ = fake
    monkeypatch.setattr(MotionPlanner, "plan_retreat",
                        lambda self, *a, **k: PlanResult(reason=FailureReason.COLLISION))
    assert lh.tick_until_done(lh.leaf(PlanRetreat("PlanRetreat"), runner)) == Status.FAILURE
    assert runner.bb.get(keys.ERROR) == "plan_failed:collision"
