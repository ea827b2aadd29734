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


def test_scan_views_a_pose_error_misplaced_are_corrected_or_dropped_by_registration() -> None:
    """Half the frames taken on the move are 3 cm off: registration drops the views it cannot bring back, and the
    cuts are still made; with every one 10 cm off no region has enough views that agree, so each is rescanned wider,
    then skipped, and nothing is cut where no view agreed."""
    result, sim, _ = run_mission(faults=["pose_error@p=0.5,by=0.03"])
    assert result.finished, result.reason
    summary = build_summary(result, sim)
    assert summary["cuts_executed"] >= 1 and all(c.outcome == "cut" for c in sim.world.cuts)
    assert min(r["fusion"]["accepted_views"] for r in summary["regions"] if r.get("fusion")) < 12  # some dropped
    _safe(result, sim)
    diverged, sim, _ = run_mission(faults=["pose_error@p=1.0,by=0.1"])
    assert diverged.outcome == "completed_with_misses", diverged.reason
    assert diverged.record.regions and all(r.status == "skipped" for r in diverged.record.regions)
    assert "rescan_wider" in diverged.record.recoveries and sim.world.cuts == []
    _safe(diverged, sim)


def test_a_slow_camera_within_the_frame_age_is_used_and_beyond_it_its_frames_are_refused() -> None:
    late, sim, _ = run_mission(faults=["slow_camera@p=1.0,lag=0.3"])
    assert late.outcome == "completed", late.reason
    assert build_summary(late, sim)["cuts_executed"] >= 1
    _safe(late, sim)
    stale, sim, _ = run_mission(faults=["slow_camera@p=1.0,lag=1.0"])
    assert stale.outcome == "completed_with_misses" and stale.reason == "no pruning region was found"
    _safe(stale, sim)
