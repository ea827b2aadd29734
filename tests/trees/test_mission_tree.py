from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import py_trees
import pytest

from core.cut import Cut
from hardware.interfaces import ShearsState
from mission.report import read_events
from mission.summary import build_summary
from perception.rules_stage import RulesOutcome
from planning.types import FailureReason, PlanResult
from sim_hw.faults import parse_fault
from sim_hw.vine_yaml import vine_from_dict
from tests.mission_helpers import no_cut, rule_cut, run_mission, simple_rules, small_config
from trees.mission_tree import create_mission_tree


def _recoveries(result) -> set[str]:
    return set(result.record.recoveries)


def test_clean_mission_completes_without_collisions_and_is_reproducible() -> None:
    r1, sim1, _ = run_mission()
    assert r1.outcome == "completed", r1.reason
    s1 = build_summary(r1, sim1)
    assert s1["collisions"] == 0 and s1["limit_violations"] == 0
    assert s1["cuts_executed"] >= 1 and all(c == "cut" for c in s1["shears_closes"])
    assert {r["status"] for r in s1["regions"]} <= {"done", "no_cut"}
    assert np.allclose(sim1.arm.q, sim1.robot.named("fold"), atol=1e-3)  # folded at the end
    assert sim1.shears.state() == ShearsState.OPEN
    r2, sim2, _ = run_mission()
    s2 = build_summary(r2, sim2)
    assert r2.robot_time_s == r1.robot_time_s
    assert [(r["id"], r["status"], r["cuts_executed"]) for r in s2["regions"]] == [
        (r["id"], r["status"], r["cuts_executed"]) for r in s1["regions"]]
    assert [c["point_m"] for r in s2["regions"] for c in r["cuts"]] == [c["point_m"] for r in s1["regions"] for c in r["cuts"]]


def test_too_few_views_triggers_a_wider_rescan() -> None:
    result, sim, _ = run_mission(faults=["camera_drop@p=0.65"])
    assert result.finished, result.reason
    assert "rescan_wider" in _recoveries(result)
    assert result.record.recoveries["rescan_wider"] <= len(result.record.regions)  # bounded: one per region


def test_unplannable_cut_tries_next_pose_then_sampling_then_is_missed() -> None:
    def rules(fusion, region, regions, views=None):
        out = simple_rules(fusion, region, regions)
        far = rule_cut(f"1.{region.id}.9", [0.3, 0.0, 1.4], [0.0, 0.0, 1.0])
        return replace(out, cuts=[far, *out.cuts])

    result, sim, _ = run_mission(rules=rules)
    assert result.outcome == "completed_with_misses" and "plan_failed" in result.reason, result.reason
    assert {"next_cut_pose", "sampling_planner"} <= _recoveries(result)
    cuts = [c for r in result.record.regions for c in r.cuts]
    assert all(c.status == "missed" for c in cuts if c.designation.endswith(".9"))
    assert any(c.status == "executed" for c in cuts if not c.designation.endswith(".9"))


def test_a_blocked_cut_is_tried_again_after_the_regions_later_cuts_and_they_clear_the_scene(tmp_path,
                                                                                          monkeypatch) -> None:
    """The first cut of each region can never be planned: it is deferred once to after the region's second cut,
    tried again, then missed; the second cut, executed in between, takes what it removes (its ``removes``: the
    fused cane above it) out of the planning scene."""
    from planning.scene import PerceivedScene

    removed: list[np.ndarray] = []
    cleared: list[tuple[int, float]] = []
    clear_near = PerceivedScene.clear_near

    def spy(self, points, radius_m=0.006, **kwargs):
        dropped = clear_near(self, points, radius_m, **kwargs)
        left = self.points
        gap = min((float(np.min(np.linalg.norm(left - p, axis=1))) for p in points[::5]), default=np.inf)
        cleared.append((dropped, gap))
        return dropped

    def rules(fusion, region, regions, views=None):
        out = simple_rules(fusion, region, regions)
        if not out.cuts:
            return out
        good = out.cuts[0]
        good.designation = f"1.{region.id}.2"
        pts = fusion.cloud.points
        good.removes = pts[(np.linalg.norm(pts - good.point, axis=1) < 0.05) & (pts[:, 2] > good.point[2] + 0.01)]
        removed.append(good.removes)
        far = rule_cut(f"1.{region.id}.1", [0.3, 0.0, 1.4], [0.0, 0.0, 1.0])
        return replace(out, cuts=[far, good])

    monkeypatch.setattr(PerceivedScene, "clear_near", spy)
    cfg = small_config()
    cfg.mission.look_after_cut = False  # the scene forgets by the model alone (with a look: what the camera sees gone)
    result, sim, runner = run_mission(cfg, rules=rules, report_dir=tmp_path)
    assert result.finished, result.reason
    regions = [r for r in result.record.regions if r.cuts]
    assert regions and removed
    for r in regions:
        far, good = r.cuts
        assert far.status == "missed" and far.recoveries.count("defer_blocked_cut") == 1
        assert "defer_blocked_cut" not in good.recoveries
    # the second cut is a real one, which the shears reach in most regions (not in region 3 of this vine)
    done = [r for r in regions if r.cuts[1].status == "executed"]
    assert len(done) >= 2, [(c.designation, c.status, c.reason) for r in regions for c in r.cuts]
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    order = [(e["designation"], e["status"]) for e in events if e["kind"] == "cut"]
    for r in regions:
        far, good = r.cuts
        assert order.index((good.designation, good.status)) < order.index((far.designation, "missed"))
    # every executed cut with something to remove cleared it: nothing within 6 mm of it stayed an obstacle (the part
    # above the cut, cleared first along the organ's axis, may already have taken all of it: then none is left here)
    executed_removing = sum(1 for r in done if r.cuts[1].cut.removes is not None and len(r.cuts[1].cut.removes))
    assert len(cleared) == executed_removing and all(gap > 0.006 for _, gap in cleared)
    assert sum(n for n, _ in cleared) > 0
    assert sim.world.collisions == [] and sim.shears.state() == ShearsState.OPEN


def test_aborted_execution_stops_and_replans_from_where_the_arm_is() -> None:
    result, sim, _ = run_mission(faults=["exec_abort@cut=1"])
    assert result.outcome == "completed"
    assert "replan_after_abort" in _recoveries(result)
    first = next(c for r in result.record.regions for c in r.cuts)
    assert first.status == "executed" and "replan_after_abort" in first.recoveries
    assert sim.world.collisions == []


def test_jammed_shears_retract_and_retry_then_skip() -> None:
    result, sim, _ = run_mission(faults=["shears_jam@n=1"])
    assert result.outcome == "completed"
    first = next(c for r in result.record.regions for c in r.cuts)
    assert first.status == "executed" and "retract_retry_after_jam" in first.recoveries
    result, sim, _ = run_mission(faults=["shears_jam@p=1.0"])
    assert result.outcome == "completed_with_misses" and not result.ok and result.finished
    cuts = [c for r in result.record.regions for c in r.cuts]
    assert cuts and all(c.status == "missed" for c in cuts)
    assert all(r.status == "missed" for r in result.record.regions if r.cuts)  # none of its cuts made: missed, not done
    assert f"{len(cuts)} of {len(cuts)} cuts missed" in result.reason, result.reason
    assert sim.shears.state() == ShearsState.OPEN  # never left closed on the vine
    assert all(c.outcome == "jam" for c in sim.world.cuts)


def test_region_is_skipped_after_bounded_failures() -> None:
    def blind_after_detection(runner) -> None:
        faults = runner.hardware.extras["sim"].faults
        if runner.record.detections and not any(s.text == "camera_drop@p=1.0" for s in faults.specs):
            faults.specs.append(parse_fault("camera_drop@p=1.0"))

    result, sim, _ = run_mission(on_tick=blind_after_detection)
    assert result.outcome == "completed_with_misses" and "skipped" in result.reason
    assert result.record.regions and all(r.status == "skipped" for r in result.record.regions)
    assert result.record.recoveries["rescan_wider"] <= 2 * len(result.record.regions)  # max_rescans x attempts


def test_a_failed_plan_back_after_a_cut_makes_no_cut_twice_and_the_next_plan_backs_out_first(monkeypatch) -> None:
    """The plan back from the first region's last cut fails, and so do its two re-plans (as when its timed spline
    grazes the vine): the region is not attempted again (a second pass would cut the stub its cut left), every close of
    the shears is a cut recorded once, and the next plan, made with the shears still on that cut, retreats along the
    tool axis before it turns away, so the arm never sweeps the jaws sideways out of the canopy."""
    from planning.tasks import MotionPlanner

    plan_back, plan_to_scan = MotionPlanner.plan_back, MotionPlanner.plan_to_scan
    failed: list[np.ndarray] = []
    engaged_plans: list[list[str]] = []

    def failing_back(self, q_start, named="detect", cut_point=None, goal=None):
        if cut_point is not None and (not failed or len(failed) < 3 and np.allclose(cut_point, failed[0])):
            failed.append(np.asarray(cut_point, float))
            return PlanResult(reason=FailureReason.COLLISION, message="validator: injected")
        res = plan_back(self, q_start, named, cut_point=cut_point, goal=goal)
        if res.ok and cut_point is not None:
            engaged_plans.append([s[0] for s in res.info["segments"]])
        return res

    def recording_scan(self, q_start, target, *args, cut_point=None, **kw):
        res = plan_to_scan(self, q_start, target, *args, cut_point=cut_point, **kw)
        if res.ok and cut_point is not None:
            engaged_plans.append([s[0] for s in res.info["segments"]])
        return res

    monkeypatch.setattr(MotionPlanner, "plan_back", failing_back)
    monkeypatch.setattr(MotionPlanner, "plan_to_scan", recording_scan)
    result, sim, _ = run_mission()
    assert result.outcome == "completed", result.reason
    assert len(failed) == 3, "the plan back from a cut and its two re-plans did not all fail"
    executed = [c.designation for r in result.record.regions for c in r.cuts if c.status == "executed"]
    assert len(executed) == len(set(executed)) == len(sim.world.cuts)  # one close per recorded cut, none repeated
    assert all(c.outcome == "cut" for c in sim.world.cuts)
    assert engaged_plans and engaged_plans[0][0] == "retreat"
    assert sim.world.collisions == [] and sim.arm.violations == []
    assert sim.shears.state() == ShearsState.OPEN


def test_estop_in_the_middle_of_a_cut_ends_safely() -> None:
    result, sim, runner = run_mission(faults=["estop@cut=1"])
    assert result.outcome == "aborted" and result.reason == "e-stop"
    assert sim.arm.health().estop
    assert sim.shears.state() == ShearsState.OPEN  # blades opened, not left on the vine
    assert [c.outcome for c in sim.world.cuts] == []  # the close was stopped before it cut
    assert np.all(sim.arm.qd == 0)


def test_region_with_no_valid_cut_is_recorded_and_left() -> None:
    result, sim, _ = run_mission(rules=no_cut)
    assert result.outcome == "completed"
    assert result.record.regions and all(r.status == "no_cut" for r in result.record.regions)
    assert sim.world.cuts == []


def test_a_region_the_rules_cannot_read_is_skipped_with_their_reason() -> None:
    def unreadable(fusion, region, regions, views=None):
        raise ValueError("rules: the closest pruning region grows 0.076 m along the cordon from the target")

    result, sim, _ = run_mission(rules=unreadable)
    assert result.outcome == "completed_with_misses"
    assert result.record.regions and all(r.status == "skipped" for r in result.record.regions)
    assert all(r.reason.startswith("no_valid_cut: rules: the closest pruning region") for r in result.record.regions), [
        r.reason for r in result.record.regions]
    assert sim.world.cuts == [] and sim.report()["collisions"] == []


def test_vine_with_no_regions() -> None:
    vine = vine_from_dict({"name": "bare", "organs": [
        {"id": 1, "class": "cordon", "points": [[-0.5, 0, 0.0], [-0.5, 0, 0.9], [0.5, 0, 0.92]], "radius_mm": 22}]})
    result, sim, _ = run_mission(vine=vine)
    assert result.outcome == "completed_with_misses" and result.record.regions == []
    assert result.reason == "no pruning region was found"
    assert np.allclose(sim.arm.q, sim.robot.named("fold"), atol=1e-3)


def test_pause_holds_the_mission_at_a_safe_point_and_resume_finishes_it() -> None:
    state = {"paused_at": None, "q": None}

    def operator(runner) -> None:
        rec = runner.record
        if state["paused_at"] is None and rec.detections:
            runner.pause()
            state["paused_at"] = runner.hardware.clock.now()
        elif state["paused_at"] is not None and state["q"] is None and runner.hardware.clock.now() - state["paused_at"] > 3.0:
            state["q"] = runner.hardware.arm.joint_state().q
            runner.resume()

    result, sim, _ = run_mission(on_tick=operator)
    assert result.outcome == "completed"
    assert state["q"] is not None


def test_a_pause_stops_the_arm_within_a_tick_and_resume_plans_again_from_where_it_stopped(tmp_path) -> None:
    """Paused in the middle of the first scan: the next tick cancels the motion (the arm slows to rest on its own
    path), the arm stays there while paused, and after the resume the scan is planned again from there."""
    from behaviours.actions.execute_trajectory import ExecuteTrajectory
    from hardware.interfaces import MotionStatus

    state: dict = {}

    def operator(runner) -> None:
        arm, now = runner.hardware.arm, runner.hardware.clock.now()
        if "motion" not in state:
            scan = next((n for n in runner.tree.root.iterate() if isinstance(n, ExecuteTrajectory)
                         and n.name == "ExecuteScan" and n.status == py_trees.common.Status.RUNNING), None)
            if scan is not None and float(np.max(np.abs(arm.joint_state().qd))) > 0.05:
                runner.pause()
                state["motion"], state["paused_at"] = scan.motion, now
        elif "cancelled" not in state:
            state["ticks"] = state.get("ticks", 0) + 1
            if state["ticks"] == 2:  # the tick after the pause cancelled it; the arm's next step begins the stop
                state["cancelled"] = state["motion"].status()
        elif "held_q" not in state and now - state["paused_at"] > 1.0:
            state["held_q"] = arm.joint_state().q
        elif "resumed" not in state and now - state["paused_at"] > 2.0:
            state["still_q"] = arm.joint_state().q
            state["resumed"] = now
            runner.resume()

    result, sim, runner = run_mission(report_dir=tmp_path / "r", on_tick=operator)
    assert result.outcome == "completed" and sim.world.collisions == []
    assert state["cancelled"] in (MotionStatus.STOPPING, MotionStatus.CANCELLED)  # within a tick of the pause
    assert np.allclose(state["held_q"], state["still_q"])  # at rest where it stopped while paused
    events = read_events(tmp_path / "r")
    hold = [e for e in events if e["kind"] == "pause_hold"]
    assert hold and hold[0]["node"] == "ScanPauseHold" and hold[0]["interrupted"]
    assert any(e["kind"] == "pause_resume" and e["node"] == "ScanPauseHold" for e in events)
    scans = [e for e in events if e["kind"] == "plan" and e.get("what") == "scan"]
    assert len(scans) >= 2 and any(e["robot_time"] >= state["resumed"] for e in scans)  # planned again after it
    assert 1.5 < result.paused_s <= 3.0
    # what the operator waits for: the pause left out, the compute the arm stood still for added
    assert 0.0 < result.compute_blocking_s <= result.compute_time_s
    assert result.cycle_time_s <= result.robot_time_s + result.compute_blocking_s - 1.5


def test_every_tree_factory_builds_without_io_and_renders() -> None:
    from behaviours.config import MissionConfig
    from trees import mission_tree as mt

    cfg = MissionConfig()
    for factory in (mt.create_mission_tree, mt.create_region_subtree, mt.create_cut_subtree, mt.create_scan_subtree,
                    mt.create_deploy_subtree):
        root = factory(cfg)
        assert py_trees.display.unicode_tree(root)
        assert py_trees.display.dot_tree(root).to_string().startswith("digraph")
    assert "SafeStop" in py_trees.display.ascii_tree(mt.create_safe_stop_subtree())
    baseline = MissionConfig(sequential_cuts=False)
    assert "BackAfterCut" in py_trees.display.ascii_tree(create_mission_tree(baseline))
    for factory in (mt.create_second_look_subtree, mt.create_follow_up_subtree):
        assert py_trees.display.unicode_tree(factory(cfg))


def test_the_optional_scans_are_in_the_tree_only_when_configured() -> None:
    """The rendered tree is the tree that runs: a branch switched off in the config is not built at all."""
    from behaviours.config import MissionConfig

    def names(cfg: MissionConfig) -> set[str]:
        return {b.name for b in create_mission_tree(cfg).iterate()}

    both = names(MissionConfig())
    assert {"SecondLookIfAsked", "FollowUpIfAsked", "ExecuteSecondLookScan", "ExecuteFollowUpScan"} <= both
    no_look = names(MissionConfig(second_look_scans=False))
    assert "SecondLookIfAsked" not in no_look and "FollowUpIfAsked" in no_look
    neither = names(MissionConfig(second_look_scans=False, follow_up_scans=False))
    assert not {n for n in neither if "SecondLook" in n or "FollowUp" in n}
    assert both - neither == {n for n in both if "SecondLook" in n or "FollowUp" in n}


def test_setup_without_hardware_says_what_is_missing() -> None:
    py_trees.blackboard.Blackboard.clear()
    tree = py_trees.trees.BehaviourTree(create_mission_tree())
    with pytest.raises(KeyError, match="hardware"):
        tree.setup()


def test_bad_mission_config_is_refused() -> None:
    from mission.config import ConfigError, load_config

    with pytest.raises(ConfigError, match="mission.max_plan_attempts"):
        load_config(None, {"mission.max_plan_attempts": 9})
    cfg = small_config()
    assert cfg.mission.sequential_cuts


def test_cut_window_keeps_the_cut_between_its_nodes() -> None:
    from types import SimpleNamespace

    from perception.rules_stage import cut_window

    mid = SimpleNamespace(s=0.10, between=(0.07, 0.13))  # midpoint between nodes N and N + 1
    assert cut_window(mid, 0.005) == (-0.025, 0.025)
    d_point = SimpleNamespace(s=0.105, between=(0.07, 0.105))  # d above node N: it may only come down
    assert cut_window(d_point, 0.005) == (-0.03, 0.0)
    tight = SimpleNamespace(s=0.02, between=(0.015, 0.024))
    assert cut_window(tight, 0.005) == (0.0, 0.0)


def test_a_mission_with_the_real_rules_is_reproducible() -> None:
    """Seeded everything (the oracle segmenter, IK seeds, OMPL's generator, iteration budgets): the same vine and
    seed give the same decisions, cut points and robot time, recoveries and slides included. Open3D runs on one
    thread here: its parallel reductions (registration, the scan's TSDF) sum in the order its threads finish, and a
    last-digit difference can move a candidate pose across a collision threshold."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    from mission.sim_mission import build_sim_mission
    from mission.summary import build_summary
    from perception.rules_stage import RulesStage

    runs = []
    o3d.utility.set_max_threads(1)
    try:
        for _ in range(2):
            cfg = small_config(seed=2)
            cfg.planning.planners.sampling_time_s = 30.0  # only the iteration budget may stop OMPL, even on a slow machine
            runner, sim, log = build_sim_mission(cfg, rules=None)
            result = runner.run()
            log.close()
            assert isinstance(result.rules, RulesStage)
            runs.append((result, build_summary(result, sim)))
    finally:
        o3d.utility.set_max_threads(0)  # Open3D's own default again
    (r1, s1), (r2, s2) = runs
    # the last region's plant graph put its cordon in the planning scene all round: the underside no camera saw, on the
    # true cordon's surface (within a few mm: its axis and diameter are measured on the front half)
    cordon = sim.vine.organs[1]
    Tb = np.linalg.inv(sim.world.T_world_base)
    axis = cordon.points @ Tb[:3, :3].T + Tb[:3, 3]
    seg = np.linspace(0.0, 1.0, 50)[:, None]
    dense = np.vstack([a + seg * (b - a) for a, b in zip(axis[:-1], axis[1:], strict=True)])
    vol = r1.rules.last.volume_points
    d, i = cKDTree(dense).query(vol)
    r_true = float(np.median(cordon.radii))
    on = np.abs(d - r_true) < 0.006
    below = on & (vol[:, 2] < dense[i, 2] - 0.7 * r_true)
    assert on.sum() > 200 and below.sum() > 50, (int(on.sum()), int(below.sum()))
    assert r1.finished and r1.robot_time_s == r2.robot_time_s
    assert [(r["id"], r["status"], r["decision"]) for r in s1["regions"]] == [
        (r["id"], r["status"], r["decision"]) for r in s2["regions"]]
    assert [c["point_m"] for r in s1["regions"] for c in r["cuts"]] == [c["point_m"] for r in s2["regions"] for c in r["cuts"]]
    assert s1["recoveries"] == s2["recoveries"] and s1["shears_closes"] == s2["shears_closes"]
    # every executed cut closed where its plan put the blades: on its point, or slid along its axis inside its window
    executed = [c for r in r1.record.regions for c in r.cuts if c.status == "executed"]
    assert executed
    for c in executed:
        cut = c.cut
        a = cut.unit_axis()
        off = float((cut.closes_at - cut.point) @ a)
        assert np.allclose(cut.closes_at, cut.point + off * a, atol=1e-9)
        assert cut.window[0] - 1e-9 <= off <= cut.window[1] + 1e-9
        assert off == pytest.approx(c.slid_m, abs=1e-9)


def test_a_detect_pose_looking_up_puts_the_canopy_above_the_cordon_in_the_planning_scene() -> None:
    cfg = small_config()
    level, _, runner_level = run_mission(cfg.model_copy(deep=True), rules=no_cut)
    cfg.mission.detect_tilts_rad = (0.6,)
    up, sim, runner_up = run_mission(cfg, rules=no_cut)
    assert level.outcome == up.outcome == "completed"
    assert "ToDetect1WithReplan" in {n.name for n in runner_up.tree.root.iterate()}
    # regions still come from the level view alone: the same regions at the same places
    assert [(r.id, r.class_name, tuple(np.round(r.origin, 4))) for r in up.record.regions] == [
        (r.id, r.class_name, tuple(np.round(r.origin, 4))) for r in level.record.regions]
    # the tilted view sees the canes well above what the level view reached
    z_level = runner_level.services.scene.layer_points("detect")[:, 2]
    z_up = runner_up.services.scene.layer_points("detect")[:, 2]
    assert np.sum(z_up > z_level.max() + 0.1) > 20, (z_level.max(), np.sort(z_up)[-5:])
    assert build_summary(up, sim)["collisions"] == 0


def test_the_detect_poses_look_up_at_every_yaw_without_swinging_the_wrist_back() -> None:
    from behaviours.config import MissionConfig
    from trees.mission_tree import detect_poses

    m = MissionConfig(detect_yaw_offsets_rad=(0.0, 0.45, -0.45), detect_tilts_rad=(0.6,))
    assert detect_poses(m) == [(0.0, 0.0), (0.0, 0.6), (0.45, 0.6), (0.45, 0.0), (-0.45, 0.0), (-0.45, 0.6)]
    assert detect_poses(MissionConfig(detect_yaw_offsets_rad=(0.0,), detect_tilts_rad=())) == [(0.0, 0.0)]


def test_a_detect_pose_no_plan_reaches_is_passed_over(tmp_path: Path) -> None:
    cfg = small_config()
    cfg.mission.detect_tilts_rad = (-0.3,)  # the first pose, the camera pitched down: the shears body meets the shoulder
    result, sim, _ = run_mission(cfg, report_dir=tmp_path / "rep")
    assert result.finished and result.record.regions, result.reason
    failures = [e for e in read_events(tmp_path / "rep") if e["kind"] == "failure" and e["step"] == "PlanToDetect0"]
    assert len(failures) == 3 and all("in collision" in e["message"] for e in failures)  # the plan and its re-plans
    assert "plan_move_again" in result.record.recoveries
    assert sim.report()["collisions"] == []


def test_an_abort_names_the_step_that_failed_and_why(monkeypatch) -> None:
    from planning.tasks import MotionPlanner

    plan_back = MotionPlanner.plan_back

    def no_fold(self, q_start, named="detect", cut_point=None, goal=None):
        if named == "fold":
            return PlanResult(reason=FailureReason.COLLISION, message="validator: the fold is blocked")
        return plan_back(self, q_start, named, cut_point=cut_point, goal=goal)

    monkeypatch.setattr(MotionPlanner, "plan_back", no_fold)
    result, sim, _ = run_mission()
    assert result.outcome == "aborted"
    assert "PlanFold: plan_failed:collision" in result.reason and "the fold is blocked" in result.reason, result.reason
    assert sim.report()["collisions"] == [] and result.final_state["shears"] == "open"


def test_the_scan_leaves_the_points_its_views_saw_past_out_of_the_planning_scene(tmp_path: Path) -> None:
    from scipy.spatial import cKDTree

    from sim_hw.planning_scene import organ_surface_points, to_base

    def off_surface(cfg, report: Path) -> tuple[int, int, list[int]]:
        result, sim, runner = run_mission(cfg, rules=no_cut, report_dir=report)
        assert result.outcome == "completed", result.reason
        fused = runner.services.scene.layer_points("fused")
        d, _ = cKDTree(to_base(sim.world, organ_surface_points(sim.vine, spacing=0.002))).query(fused)
        dropped = [e.get("free_points_dropped", 0) for e in read_events(report) if e["kind"] == "fused"]
        return int(np.sum(d > 0.006)), len(fused), dropped

    # the filter of the raw scan (planning.scan_surface.method: points); the TSDF surface has its own tests
    cfg = small_config()
    cfg.planning.scan_surface.method = "points"
    cfg.mission.fused_free_views = 0
    off_all, n_all, dropped_none = off_surface(cfg, tmp_path / "all")
    cfg = small_config()
    cfg.planning.scan_surface.method = "points"
    off_kept, n_kept, dropped = off_surface(cfg, tmp_path / "filtered")
    assert dropped_none and not any(dropped_none) and all(k > 0 for k in dropped)
    # voxels well off every organ's surface (mixed pixels, noise) are fewer; the surfaces themselves stay
    assert off_kept < 0.75 * off_all, (off_kept, off_all, n_kept, n_all)
    assert n_kept - off_kept >= 0.9 * (n_all - off_all), (n_kept, n_all, off_kept, off_all)


def test_the_rules_stages_organ_volumes_join_the_planning_scene() -> None:
    class VolumeRules:
        """simple_rules, plus a ring of wood 12 cm below each region's target, as a plant graph's unseen backs."""

        def __init__(self) -> None:
            self.rings: list[np.ndarray] = []

        def __call__(self, fusion, region, regions, views=None):
            a = np.linspace(0.0, 2.0 * np.pi, 24, endpoint=False)
            ring = np.asarray(region.target, float) + [0.0, 0.0, -0.12] + 0.02 * np.c_[np.cos(a), np.sin(a), 0 * a]
            self.rings.append(ring)
            return replace(simple_rules(fusion, region, regions, views), volume_points=ring)

    # the ring lies in space the scan may have seen empty: keep every hidden point (the filter has its own test)
    cfg = small_config()
    cfg.planning.scan_surface.hidden_past_views = 0
    rules = VolumeRules()
    result, _, runner = run_mission(cfg, rules=rules)
    assert result.outcome == "completed" and rules.rings
    hidden = runner.services.scene.layer_points("hidden")
    for ring in rules.rings:
        d = np.linalg.norm(hidden[None, :, :] - ring[:, None, :], axis=2).min(axis=1)
        assert np.all(d < 0.006), d.max()


class FollowUpRules:
    """``simple_rules`` asking for a follow-up scan ``offset`` from its cut; the follow-up moves the cut 1 cm along
    the cane and says so. Counts the views each follow-up fused."""

    def __init__(self, offset=(0.0, 0.0, 0.06)) -> None:
        self.offset = np.asarray(offset, float)
        self.cuts: dict[int, list[Cut]] = {}
        self.fused_views: list[int] = []

    def __call__(self, fusion, region, regions, views=None):
        out = simple_rules(fusion, region, regions, views)
        self.cuts[region.id] = out.cuts
        return replace(out, follow_up=out.cuts[0].point + self.offset if out.cuts else None)

    def follow_up_of(self, fusion, region):
        self.fused_views.append(len(fusion.registration.views))
        c = self.cuts[region.id][0]
        return RulesOutcome("spur cut", [replace(c, point=c.point + 0.01 * c.axis)], note="moved")


def test_a_follow_up_scan_the_rules_ask_for_is_made_and_its_cuts_are_the_ones_executed(tmp_path: Path) -> None:
    rules = FollowUpRules()
    result, sim, _ = run_mission(rules=rules, report_dir=tmp_path)
    assert result.finished, result.reason
    asked = [r for r in result.record.regions if rules.cuts.get(r.id)]
    assert asked and all(r.follow_up == "moved" for r in asked)
    views = small_config().planning.tasks.scan_views
    assert rules.fused_views and all(n == 2 * views for n in rules.fused_views), rules.fused_views  # both scans
    assert all(r.fusion["follow_up"]["accepted_views"] > r.fusion["accepted_views"] for r in asked)
    executed = [c.cut.point for r in asked for c in r.cuts if c.status == "executed"]
    moved = [c.point + 0.01 * c.axis for r in asked for c in rules.cuts[r.id]]
    assert executed and all(any(np.allclose(p, m) for m in moved) for p in executed)
    assert {e["kind"] for e in read_events(tmp_path)} >= {"follow_up"}
    assert sim.report()["collisions"] == []


def test_a_follow_up_that_cannot_be_planned_keeps_the_first_plan_and_the_mission_goes_on() -> None:
    rules = FollowUpRules(offset=(3.0, 0.0, 0.0))  # out of reach
    result, sim, _ = run_mission(rules=rules)
    assert result.outcome == "completed", result.reason
    assert not rules.fused_views and all(r.follow_up == "" for r in result.record.regions)
    first = [c.point for cuts in rules.cuts.values() for c in cuts]
    executed = [c.cut.point for r in result.record.regions for c in r.cuts if c.status == "executed"]
    assert executed and all(any(np.allclose(p, f) for f in first) for p in executed)


def test_follow_up_scans_can_be_turned_off() -> None:
    cfg = small_config()
    cfg.mission.follow_up_scans = False
    rules = FollowUpRules()
    result, _, _ = run_mission(cfg, rules=rules)
    assert result.outcome == "completed" and not rules.fused_views


class SecondLookRules:
    """``simple_rules`` asking for a second look (pattern ``factor`` times wider) on every region's first plan and on
    every plan after it (the tree must look once); the plan after the second look moves the cut 1 cm along the cane.
    Keeps the camera positions each call saw; ``fail_again``: the call on both scans raises, as a rules stage that
    cannot read the cloud does."""

    def __init__(self, factor: float = 1.6, fail_again: bool = False) -> None:
        self.factor, self.fail_again = factor, fail_again
        self.calls: dict[int, list[np.ndarray]] = {}
        self.cuts: dict[int, list[Cut]] = {}  # the first plan's
        self.after: dict[int, list[Cut]] = {}  # the plan after the second look

    def __call__(self, fusion, region, regions, views=None):
        frames = views[0] if views is not None else []
        self.calls.setdefault(region.id, []).append(np.array([f.T_base_camera[:3, 3] for f in frames]))
        again = len(self.calls[region.id]) > 1
        if again and self.fail_again:
            raise ValueError("rules: no cordon in the cloud")
        out = simple_rules(fusion, region, regions, views)
        cuts = out.cuts
        if again and cuts:
            cuts = [replace(c, point=c.point + 0.01 * c.axis) for c in cuts]
            self.after[region.id] = cuts
        elif cuts:
            self.cuts[region.id] = cuts
        return replace(out, cuts=cuts, second_look=self.factor)


def test_a_second_look_the_rules_ask_for_scans_wider_and_its_plan_is_the_one_executed(tmp_path: Path) -> None:
    rules = SecondLookRules()
    result, sim, _ = run_mission(rules=rules, report_dir=tmp_path)
    # Every cut is the rules' synthetic one (8 cm up the cane, then 1 cm further): the shears may not fit at one,
    # and a cut the planner refuses is missed, the mission going on; what matters here is which plan is used.
    missed = [c for r in result.record.regions for c in r.cuts if c.status != "executed"]
    assert result.outcome in ("completed", "completed_with_misses"), result.reason
    assert all(c.status == "missed" and c.reason.startswith("plan_failed") for c in missed), missed
    views = small_config().planning.tasks.scan_views
    looked = [r for r in result.record.regions if r.id in rules.cuts]
    assert looked and all(len(rules.calls[r.id]) == 2 for r in looked)  # once each, though every plan asks again
    for r in looked:
        first, both = rules.calls[r.id]
        assert len(first) == views and len(both) == 2 * views  # the first scan's frames, then both scans'
        spread = [float(np.ptp(p, axis=0).sum()) for p in (both[:views], both[views:])]  # the cameras' box
        assert spread[1] > 1.3 * spread[0], spread  # the second pattern is wider (1.6 times its angles)
        assert r.second_look.startswith("second look made") and r.fusion["second_look"]["accepted_views"] > views
    planned = [c.cut.point for r in looked for c in r.cuts]  # executed or refused by the planner
    executed = [c.cut.point for r in looked for c in r.cuts if c.status == "executed"]
    after = [c.point for cuts in rules.after.values() for c in cuts]
    assert executed and all(any(np.allclose(p, m) for m in after) for p in planned)
    assert any(e["kind"] == "decision" and e.get("second_look") for e in read_events(tmp_path))
    assert sim.report()["collisions"] == []


def test_a_second_look_the_rules_cannot_read_keeps_the_first_plan_and_the_mission_goes_on() -> None:
    rules = SecondLookRules(fail_again=True)
    result, sim, _ = run_mission(rules=rules)
    assert result.outcome == "completed", result.reason
    assert rules.cuts and all(len(rules.calls[rid]) == 2 for rid in rules.cuts)
    assert all(r.second_look == "" for r in result.record.regions)
    first = [c.point for cuts in rules.cuts.values() for c in cuts]
    executed = [c.cut.point for r in result.record.regions for c in r.cuts if c.status == "executed"]
    assert executed and all(any(np.allclose(p, f) for f in first) for p in executed)
    assert sim.report()["collisions"] == [] and sim.shears.state() == ShearsState.OPEN


def test_second_looks_can_be_turned_off() -> None:
    cfg = small_config()
    cfg.mission.second_look_scans = False
    rules = SecondLookRules()
    result, _, _ = run_mission(cfg, rules=rules)
    assert result.outcome == "completed" and rules.calls and all(len(c) == 1 for c in rules.calls.values())


def test_each_executed_cut_is_looked_at_before_the_scene_forgets_what_it_removed(tmp_path: Path) -> None:
    """With ``mission.look_after_cut`` (the default) a depth frame is taken from where the shears cut, right before
    the cut is recorded; without it, none."""
    result, _, _ = run_mission(report_dir=tmp_path / "look")
    events = read_events(tmp_path / "look")
    executed = [i for i, e in enumerate(events) if e["kind"] == "cut" and e["status"] == "executed"]
    assert result.outcome == "completed" and executed
    for i in executed:
        frames = [e for e in events[max(0, i - 3):i] if e["kind"] == "frame"]
        assert frames and frames[-1]["role"] == "cut" and frames[-1]["step"] == "LookAtCut"
    cfg = small_config()
    cfg.mission.look_after_cut = False
    run_mission(cfg, report_dir=tmp_path / "no_look")
    assert not [e for e in read_events(tmp_path / "no_look") if e["kind"] == "frame" and e["role"] == "cut"]
