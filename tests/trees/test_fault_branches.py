"""Each injected fault kind beyond the first four triggers its branch of the tree, and the mission ends safe."""

from __future__ import annotations

from mission.summary import build_summary
from tests.mission_helpers import run_mission, small_config


def _safe(result, sim) -> None:
    fs = result.final_state
    assert fs["arm_at_rest"] and fs["shears"] == "open", fs
    assert sim.world.collisions == [] and sim.arm.violations == []


def test_a_fault_the_shears_report_is_cleared_and_the_cut_retried() -> None:
    result, sim, _ = run_mission(faults=["shears_fault@n=1"])
    assert result.finished, result.reason
    first = next(c for r in result.record.regions for c in r.cuts)
    assert first.status == "executed" and "retract_retry_after_jam" in first.recoveries
    assert [c.outcome for c in sim.world.cuts][:2] == ["jam", "cut"]
    _safe(result, sim)


def test_depth_holes_are_survived_by_fusion_or_a_wider_rescan() -> None:
    result, sim, _ = run_mission(faults=["depth_holes@p=1.0"])
    assert result.finished, result.reason
    assert sum(f.kind == "depth_holes" for f in sim.faults.fired) >= 12
    assert build_summary(result, sim)["cuts_executed"] >= 1
    _safe(result, sim)


def test_stale_joint_states_stop_the_mission_safely_and_it_backs_out_once_they_return() -> None:
    result, sim, _ = run_mission(faults=["joint_states_stale@cut=1,for=1.5"])
    assert result.outcome == "aborted" and result.reason.startswith("arm fault: joint states lost"), result.reason
    assert not result.final_state["in_canopy"]  # backed out once the joint states came back
    _safe(result, sim)


def test_a_failed_plan_is_made_again_for_a_move_and_passed_to_the_next_pose_for_a_cut() -> None:
    result, sim, _ = run_mission(faults=["plan_fail@n=1", "plan_fail@cut=1"])
    assert result.finished, result.reason
    assert {"plan_move_again", "next_cut_pose"} <= set(result.record.recoveries), result.record.recoveries
    _safe(result, sim)


def test_a_detect_pose_that_cannot_be_reached_is_passed_over() -> None:
    """The only detect pose's move fails with its re-plans: the deploy goes on, no region is found, the arm folds."""
    result, sim, _ = run_mission(small_config(), faults=["plan_fail@n=1", "plan_fail@n=2", "plan_fail@n=3"])
    assert result.outcome == "completed_with_misses" and result.reason == "no pruning region was found"
    _safe(result, sim)


def test_missed_and_false_detections() -> None:
    blind, sim, _ = run_mission(faults=["missed_detection@p=1.0"])
    assert blind.outcome == "completed_with_misses" and blind.reason == "no pruning region was found"
    _safe(blind, sim)
    seeing, sim, _ = run_mission(faults=["false_detection@p=1.0"])
    assert seeing.finished, seeing.reason
    assert sum(f.kind == "false_detection" for f in sim.faults.fired) >= 10
    _safe(seeing, sim)
