from __future__ import annotations

import numpy as np
import pytest

from core.cut import Cut
from hardware.interfaces import MotionStatus
from planning.types import FailureReason, PlanResult
from tests.planning_fixtures import example_sim, planner_for, target_on
from tests.simtools import run_until_done


def test_plan_to_cut_engages_and_the_fake_cuts() -> None:
    sim = example_sim()
    mp = planner_for(sim)
    q0 = sim.robot.named("detect")
    sim.arm.q = q0.copy()
    nodes = sim.vine.nodes_of(3)
    target = target_on(sim, 3, (nodes[1].parent_s + nodes[2].parent_s) / 2, "1.1.1")
    res = mp.plan_to_cut(q0, target)
    assert res.ok, res.message
    assert [s[0] for s in res.info["segments"]] == ["transit", "approach"]
    T = sim.robot.fk(res.trajectory.q[-1], "shears_tcp")
    assert np.linalg.norm(T[:3, 3] - target.point) < 2e-3
    assert abs(T[:3, 1] @ (target.axis / np.linalg.norm(target.axis))) > np.cos(np.radians(50))
    run_until_done(sim, sim.arm.execute(res.trajectory))
    assert sim.world.collisions == [] and sim.arm.violations == []
    a = sim.shears.close()
    run_until_done(sim, a)
    assert a.cut.outcome == "cut" and a.cut.organ == 3
    assert [n.id for n in sim.vine.nodes_of(3)] == [4, 5]  # two count nodes kept
    run_until_done(sim, sim.shears.open())
    back = mp.plan_back(sim.arm.q, "detect", cut_point=target.point)
    assert back.ok, back.message
    assert [s[0] for s in back.info["segments"]] == ["retreat", "transit"]
    m = sim.arm.execute(back.trajectory)
    run_until_done(sim, m)
    assert m.status() == MotionStatus.SUCCEEDED and np.allclose(sim.arm.q, q0, atol=1e-6)
    assert sim.world.collisions == []


def test_plan_to_cut_sequential_goes_from_cut_to_cut() -> None:
    sim = example_sim()
    mp = planner_for(sim)
    q0 = sim.robot.named("detect")
    first = target_on(sim, 3, 0.12, "1.1.1")
    r1 = mp.plan_to_cut(q0, first)
    assert r1.ok, r1.message
    second = target_on(sim, 2, 0.055, "1.1.2")  # on the spur, above the basal cane
    r2 = mp.plan_to_cut_sequential(r1.trajectory.q[-1], first.point, second)
    assert r2.ok, r2.message
    assert [s[0] for s in r2.info["segments"]] == ["retreat", "re-aim", "approach"]
    T = sim.robot.fk(r2.trajectory.q[-1], "shears_tcp")
    assert np.linalg.norm(T[:3, 3] - second.point) < 2e-3
    # the jaws may touch near both cuts on the way in; leaving the second cut retraces that way with the same allowance
    engaged = r2.info["engaged_points"]
    assert engaged.shape == (2, 3) and np.allclose(engaged[0], r2.info["cut_point"]) and np.allclose(engaged[1], first.point)
    back = mp.plan_back(r2.trajectory.q[-1], "detect", cut_point=engaged)
    assert back.ok, back.message
    sim.arm.q = q0.copy()
    for traj in (r1.trajectory, r2.trajectory, back.trajectory):
        run_until_done(sim, sim.arm.execute(traj))
    assert sim.world.collisions == [] and sim.arm.violations == []


def test_unreachable_cut_fails_with_a_reason() -> None:
    sim = example_sim()
    mp = planner_for(sim)
    target = target_on(sim, 1, 0.05, "far")  # on the trunk, 0.9 m away and inside the cordon
    target.point = target.point + np.array([0.0, 0.0, -0.6])
    res = mp.plan_to_cut(sim.robot.named("detect"), target)
    assert not res.ok and res.reason in (FailureReason.IK, FailureReason.COLLISION) and res.trajectory is None


def test_plan_to_scan_runs_the_square_pattern_around_the_target() -> None:
    sim = example_sim()
    mp = planner_for(sim)
    target = target_on(sim, 2, 0.04).point
    res = mp.plan_to_scan(sim.robot.named("detect"), target)
    assert res.ok, res.message
    times, poses = res.info["capture_times"], res.info["capture_poses"]
    assert len(times) == 12 == len(poses) and times == sorted(times)
    assert res.info["scan_start_time"] < times[0] < times[-1] <= res.trajectory.duration
    yaws = []
    for T in poses:
        to_target = target - T[:3, 3]
        assert abs(np.linalg.norm(to_target) - res.info["scan_distance_m"]) < 0.02
        off_axis = np.linalg.norm(np.cross(T[:3, 2], to_target / np.linalg.norm(to_target)))
        assert off_axis < 0.03  # the target stays in the middle of the image
        yaws.append(np.degrees(np.arctan2(-to_target[1], to_target[0])))
    assert max(yaws) - min(yaws) > 15.0  # the square spans +-10 deg of yaw
    sim.arm.q = sim.robot.named("detect")
    run_until_done(sim, sim.arm.execute(res.trajectory))
    assert sim.world.collisions == [] and sim.arm.violations == []


def _engaged_on_the_basal_cane(sim, mp) -> tuple[Cut, PlanResult]:
    """A plan from the detect pose that engages the shears on the basal cane, 12 cm up (the arm left at detect)."""
    sim.arm.q = sim.robot.named("detect")
    cut = target_on(sim, 3, 0.12, "1.1.1")
    engage = mp.plan_to_cut(sim.arm.q.copy(), cut)
    assert engage.ok, engage.message
    return cut, engage


def test_plan_to_scan_from_a_cut_retreats_along_the_tool_axis_first() -> None:
    sim = example_sim()
    mp = planner_for(sim)
    cut, engage = _engaged_on_the_basal_cane(sim, mp)
    run_until_done(sim, sim.arm.execute(engage.trajectory))
    q_cut = sim.arm.q.copy()
    res = mp.plan_to_scan(q_cut, target_on(sim, 2, 0.04).point, cut_point=cut.point)
    assert res.ok, res.message
    names = [s[0] for s in res.info["segments"]]
    assert names == ["retreat", "transit", "scan"]
    t_retreat = res.info["segments"][0][3]
    assert res.info["scan_start_time"] >= t_retreat and res.info["capture_times"][0] > t_retreat
    T0 = sim.robot.fk(q_cut, "shears_tcp")
    k = int(np.searchsorted(res.trajectory.t, t_retreat))
    back = sim.robot.fk(res.trajectory.q[k], "shears_tcp")[:3, 3] - T0[:3, 3]
    assert back @ T0[:3, 2] < -0.04 and np.linalg.norm(np.cross(back, T0[:3, 2])) < 0.01  # straight back out
    run_until_done(sim, sim.arm.execute(res.trajectory))
    assert sim.world.collisions == [] and sim.arm.violations == []


def test_plan_back_tries_another_transit_when_the_timed_trajectory_fails_the_validator(monkeypatch) -> None:
    sim = example_sim()
    mp = planner_for(sim)
    cut, engage = _engaged_on_the_basal_cane(sim, mp)
    finish, calls = mp._finish, []

    def flaky(q_start, segments, **info):
        calls.append([s.result.planner for s in segments])
        if len(calls) == 1:
            return PlanResult(reason=FailureReason.COLLISION, message="validator: shears_jaw_b touches vine:1")
        return finish(q_start, segments, **info)

    monkeypatch.setattr(mp, "_finish", flaky)
    back = mp.plan_back(engage.trajectory.q[-1], "detect", cut_point=cut.point)
    assert back.ok, back.message
    assert len(calls) == 2 and calls[1][-1] == "sampling"  # the same retreat, a sampling transit
    monkeypatch.setattr(mp, "_finish", lambda q, segs, **kw: PlanResult(reason=FailureReason.COLLISION,
                                                                         message="validator: always"))
    calls.clear()
    failed = mp.plan_back(engage.trajectory.q[-1], "detect", cut_point=cut.point)
    assert not failed.ok and failed.message == "validator: always"  # bounded: gives up with the last reason


def test_a_blocked_cut_slides_along_its_organ_inside_its_window() -> None:
    """A plate under the pruning point, its top 1 mm above it, reaching 2 cm round the organ (short of the shears'
    head, 2.5 cm behind the blade centre), blocks every pose there (the hook is 6 mm thick along the organ); the
    planner slides the cut up the organ inside the window it was given, and not at all without one."""

    sim = example_sim()
    mp = planner_for(sim)
    q0 = sim.robot.named("detect")
    nodes = sim.vine.nodes_of(3)
    t = target_on(sim, 3, (nodes[1].parent_s + nodes[2].parent_s) / 2, "1.1.1")
    a = t.axis / np.linalg.norm(t.axis)
    R = np.linalg.qr(np.column_stack([a, np.eye(3)[:, 0], np.eye(3)[:, 1]]))[0]
    R = np.column_stack([R[:, 1], np.cross(a, R[:, 1]), a])  # z along the organ
    T_box = np.eye(4)
    T_box[:3, :3], T_box[:3, 3] = R, t.point - 0.009 * a
    mp.world.add_box("plate", T_box, (0.04, 0.04, 0.02))
    stuck = mp.plan_to_cut(q0, t)
    assert not stuck.ok and stuck.reason == FailureReason.COLLISION
    res = mp.plan_to_cut(q0, Cut(t.point, t.axis, t.designation, window=(-0.01, 0.01)))
    assert res.ok, res.message
    assert res.info["cut_slide_m"] == 0.006  # +3 mm still touches the plate; the slides go +3, -3, +6, -6 mm
    T = sim.robot.fk(res.trajectory.q[-1], "shears_tcp")
    assert np.linalg.norm(T[:3, 3] - (t.point + 0.006 * a)) < 2e-3
    assert np.allclose(res.info["cut_point"], t.point + 0.006 * a, atol=1e-9)


def test_a_cuts_window_is_checked_and_bounds_the_offsets() -> None:

    t = Cut(np.zeros(3), np.array([0.0, 0.0, 2.0]), "1.1.1", window=(-0.004, 0.01))
    assert [round(o, 4) for o, _ in t.points((0.003, -0.003, 0.006, -0.006))] == [0.0, 0.003, -0.003, 0.006]
    assert np.allclose(t.points((0.006,))[1][1], [0.0, 0.0, 0.006])
    with pytest.raises(ValueError, match="cut 1.1.2 window"):
        Cut(np.zeros(3), np.array([0.0, 0.0, 1.0]), "1.1.2", window=(0.002, 0.01))
    with pytest.raises(ValueError, match="cut 1.1.3 axis: must not be zero"):
        Cut(np.zeros(3), np.zeros(3), "1.1.3")
    with pytest.raises(ValueError, match="cut 1.1.4 point"):
        Cut(np.array([0.0, np.nan, 0.0]), np.array([0.0, 0.0, 1.0]), "1.1.4")


def test_a_scan_edge_that_swings_the_camera_off_the_pattern_is_caught() -> None:
    """A joint-interpolated edge between two IK branches can sweep the camera far from the straight edge
    between its corners (its frames would see nothing); the check samples the joint segment, not its ends."""
    sim = example_sim()
    mp = planner_for(sim)
    q0 = sim.robot.named("detect")
    q1 = q0.copy()
    q1[0] += np.pi  # the same arm, turned to the other side of the base
    cam = "camera_color_optical_frame"
    a, b = sim.robot.fk(q0, cam)[:3, 3], sim.robot.fk(q1, cam)[:3, 3]
    radius = float(np.hypot(*a[:2]))
    assert mp._camera_deviation(np.array([q0, q1]), a, b) > 0.8 * radius
    assert mp._camera_deviation(np.array([q0, q0]), a, a) < 1e-9


def test_a_plan_whose_timed_trajectory_fails_the_validator_falls_back_to_the_next_pose() -> None:
    sim = example_sim()
    mp = planner_for(sim)
    q0 = sim.robot.named("detect")
    target = target_on(sim, 3, 0.12, "1.1.1")
    real = mp._finish
    calls: list[np.ndarray] = []

    def finish_failing_first(q_start, segments, **info):
        if "cut_pose" not in info:  # the retreat checked from a finished cut pose (``_no_way_out``)
            return real(q_start, segments, **info)
        calls.append(info["cut_pose"])
        if len(calls) == 1:  # as if the spline had strayed into the vine
            return PlanResult(reason=FailureReason.COLLISION, message="validator: shears_body touches vine:0", planner="task")
        return real(q_start, segments, **info)

    mp._finish = finish_failing_first
    res = mp.plan_to_cut(q0, target)
    assert res.ok, res.message
    assert len(calls) == 2 and not np.allclose(calls[0], calls[1])
    assert res.info["cut_pose_rank"] == 1 and np.allclose(res.info["cut_pose"], calls[1])
    # when every finished plan fails, the failure says so
    mp._finish = lambda q_start, segments, **info: (PlanResult(reason=FailureReason.COLLISION,
                                                               message="validator: shears_body touches vine:0", planner="task")
                                                    if "cut_pose" in info else real(q_start, segments, **info))
    bad = mp.plan_to_cut(q0, target)
    assert not bad.ok and bad.reason == FailureReason.COLLISION and "validator" in bad.message and "1.1.1" in bad.message


class _NoBackingOff:
    """The task's approach planner, but a back-off along the tool axis from a refused configuration fails (as when
    IK leaves the line part way): what the cut-pose search must see before it settles on a pose."""

    name = "no_backing_off"

    def __init__(self, inner, refuse) -> None:
        self.inner, self.refuse, self.refused = inner, refuse, 0

    failure = PlanResult(reason=FailureReason.CARTESIAN_INCOMPLETE, message="IK failed at 24% of the line",
                         planner="no_backing_off")

    def blocks(self, T0: np.ndarray, move: np.ndarray) -> bool:
        """Whether the blade centre's ``move`` from the pose ``T0`` is refused: any back-off."""
        return float(move @ T0[:3, 2]) < -0.01

    def plan(self, ctx, q_start, goal):
        if goal.T is not None:
            T0 = ctx.robot.fk(q_start, "shears_tcp")
            if self.blocks(T0, goal.T[:3, 3] - T0[:3, 3]) and self.refuse(q_start):
                self.refused += 1
                return self.failure
        return self.inner.plan(ctx, q_start, goal)


def _first_cut():
    """The example vine, its planner, the detect configuration, cut 1.1.1 and its plan (the best pose)."""
    sim = example_sim()
    mp = planner_for(sim)
    q0 = sim.robot.named("detect")
    target = target_on(sim, 3, 0.12, "1.1.1")
    first = mp.plan_to_cut(q0, target)
    assert first.ok and first.info["cut_pose_rank"] == 0, first.message
    return sim, mp, q0, target, first


def test_a_cut_pose_with_no_retreat_is_passed_over_for_one_that_can_be_left() -> None:
    sim, mp, q0, target, first = _first_cut()
    stuck = first.info["cut_q"]
    mp.approach_planner = _NoBackingOff(mp.approach_planner, lambda q: np.allclose(q, stuck, atol=1e-6))
    res = mp.plan_to_cut(q0, target)
    assert res.ok, res.message
    assert mp.approach_planner.refused >= 1 and res.info["cut_pose_rank"] >= 1
    assert not np.allclose(res.info["cut_q"], stuck, atol=1e-6)
    out = mp.plan_retreat(res.info["cut_q"], res.info["engaged_points"])
    assert out.ok, out.message
    # no pose of the cut can be left: no plan, and the failure says why
    mp.approach_planner = _NoBackingOff(mp.approach_planner.inner, lambda q: True)
    bad = mp.plan_to_cut(q0, target)
    assert not bad.ok and "no retreat from the cut pose" in bad.message and "1.1.1" in bad.message


class _NoStraightBack(_NoBackingOff):
    """A back-off straight along the tool axis fails; one tilted off it plans (a hook wrapped round wood)."""

    failure = PlanResult(reason=FailureReason.COLLISION, message="shears_hook_2 touches vine:7", planner="no_straight_back")

    def blocks(self, T0: np.ndarray, move: np.ndarray) -> bool:
        along = float(move @ T0[:3, 2])
        return along < -0.01 and float(np.linalg.norm(move - along * T0[:3, 2])) < 0.01


def test_a_cut_left_sideways_when_straight_back_drags_the_hook() -> None:
    sim, mp, q0, target, first = _first_cut()
    stuck = first.info["cut_q"]
    mp.approach_planner = _NoStraightBack(mp.approach_planner, lambda q: np.allclose(q, stuck, atol=1e-6))
    out = mp.plan_retreat(stuck, first.info["engaged_points"])
    assert out.ok, out.message
    assert mp.approach_planner.refused == len(mp.cfg.tasks.approach_distances_m)  # every straight one, then tilted
    T0, T1 = (sim.robot.fk(q, "shears_tcp") for q in (stuck, out.trajectory.q[-1]))
    move = T1[:3, 3] - T0[:3, 3]
    along = float(move @ T0[:3, 2])
    tilt = np.degrees(np.arctan2(np.linalg.norm(move - along * T0[:3, 2]), -along))
    assert along < -0.05 and tilt == pytest.approx(mp.cfg.tasks.retreat_tilts_deg[0], abs=3.0)
    # with no tilt configured, the same cut pose has no way out and the next pose is taken
    mp.cfg.tasks.retreat_tilts_deg = ()
    assert not mp.plan_retreat(stuck, first.info["engaged_points"]).ok
    res = mp.plan_to_cut(q0, target)
    assert res.ok and not np.allclose(res.info["cut_q"], stuck, atol=1e-6), res.message


def test_a_cut_pose_whose_timed_retreat_fails_the_validator_is_passed_over() -> None:
    _, mp, q0, target, first = _first_cut()
    stuck = first.info["cut_q"]
    real = mp._finish

    def retreat_strays(q_start, segments, **info):  # the spline of a retreat from that pose drags the hook
        if [s.name for s in segments] == ["retreat"] and np.allclose(q_start, stuck, atol=1e-6):
            return PlanResult(reason=FailureReason.COLLISION, message="validator: shears_hook_2 touches vine:7",
                              planner="task")
        return real(q_start, segments, **info)

    mp._finish = retreat_strays
    res = mp.plan_to_cut(q0, target)
    assert res.ok and res.info["cut_pose_rank"] >= 1 and not np.allclose(res.info["cut_q"], stuck, atol=1e-6), res.message
    assert mp.plan_retreat(res.info["cut_q"], res.info["engaged_points"]).ok
    failed = mp.plan_retreat(stuck, first.info["engaged_points"])
    assert not failed.ok and "validator" in failed.message
