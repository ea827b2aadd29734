from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planning.collision import CollisionWorld
from planning.config import CollisionConfig, PlanningConfig
from planning.cut_poses import cut_pose_candidates
from planning.ik import IKSolver
from planning.planners import (
    CartesianPlanner,
    Goal,
    JointInterpolationPlanner,
    PlanContext,
    SamplingPlanner,
    alternatives,
    fallbacks,
)
from planning.robot_model import RobotModel
from planning.timing import ptp_trajectory, sampled_extremes, smooth_stop, toppra_optimal_duration, toppra_trajectory
from planning.types import FailureReason, JointTrajectory
from planning.validate import validate_trajectory

Q_A = np.array([0.0, 0.5, 0.0, 1.5, 0.0, 1.0, 0.0])


def _free_world(robot: RobotModel) -> CollisionWorld:
    w = CollisionWorld(robot)
    w.add_ground(-0.5)
    return w


# ---------------------------------------------------------------------------------------------- IK
def test_ik_reaches_random_poses_within_limits(robot: RobotModel) -> None:
    ik = IKSolver(robot)
    rng = np.random.default_rng(3)
    for _ in range(15):
        q = robot.random_configuration(rng, 0.3)
        T = robot.fk(q, "shears_tcp")
        sols = ik.solve(T, robot.named("detect"), rng=rng)
        assert sols, "reachable pose must be solved"
        Ts = robot.fk(sols[0], "shears_tcp")
        assert np.linalg.norm(Ts[:3, 3] - T[:3, 3]) < 1e-3
        assert np.allclose(Ts[:3, :3], T[:3, :3], atol=2e-2)
        assert robot.within_limits(sols[0])


def test_ik_axis_mode_leaves_roll_free_and_prefers_the_seed(robot: RobotModel) -> None:
    ik = IKSolver(robot)
    T = robot.fk(Q_A, "shears_tcp")
    sols = ik.solve(T, Q_A + 0.05, axis_only=True)
    assert sols and np.max(np.abs(sols[0] - Q_A)) < 0.3
    Ts = robot.fk(sols[0], "shears_tcp")
    assert np.linalg.norm(Ts[:3, 3] - T[:3, 3]) < 1e-3 and Ts[:3, 2] @ T[:3, 2] > 0.9999


def test_ik_fails_cleanly_out_of_reach_and_rejects_nan(robot: RobotModel) -> None:
    ik = IKSolver(robot)
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.5]
    assert ik.solve(T, robot.named("detect")) == []
    T[0, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        ik.solve(T, robot.named("detect"))


# ---------------------------------------------------------------------------------------------- collision
def test_collision_world_sees_ground_wire_plane_vine_and_self(robot: RobotModel) -> None:
    w = CollisionWorld(robot)
    down = np.array([0.0, 1.9, 0.0, 0.3, 0.0, 0.5, 0.0])  # arm reaching forward and down
    assert not w.in_collision(Q_A)
    w.add_ground(robot.fk(down, "shears_tcp")[2, 3] + 0.02)
    assert any(o == "ground" for _, o in w.contacts(down))
    p = robot.fk(Q_A, "shears_tcp")[:3, 3]
    w.set_vine_points(np.array([p + [0.0, 0.0, 0.08]]))  # a vine point just above the blades
    assert w.vine_sphere_count == 1
    w2 = CollisionWorld(robot)
    w2.add_wire(p + [0, -0.5, -0.1], p + [0, 0.5, -0.1], 0.002)
    w2.add_front_plane(p + [-0.05, 0.0, 0.0], np.array([-1.0, 0.0, 0.0]))
    names = {o for _, o in w2.contacts(Q_A)}
    assert "front_plane" in names
    selfhit = np.array([0.0, -0.34, 3.14, -2.54, 0.0, -0.87, 1.57])  # Retract with the D405 turned into the arm
    assert any(o == "d405_body" for _, o in CollisionWorld(robot).contacts(selfhit))


def test_self_collision_prefilter_agrees_with_checking_every_pair(robot: RobotModel) -> None:
    import fcl

    w = CollisionWorld(robot)
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(400):
        q = robot.random_configuration(rng)
        got = sorted(w.contacts(q))
        every = sorted((w._bodies[i].name, w._bodies[j].name) for i, j in w._self_pairs
                       if fcl.collide(w._arm_objs[i], w._arm_objs[j], fcl.CollisionRequest(), fcl.CollisionResult()))
        assert got == every, q
        hits += bool(every)
    assert hits > 0  # the sample holds self-collisions, so the comparison means something


def test_body_transforms_compose_the_frames_and_the_body_offsets(robot: RobotModel) -> None:
    q = np.array([0.3, -0.4, 1.0, 1.2, -0.5, 0.7, 2.0])
    Ts = robot.body_transforms(q)
    assert Ts.shape == (len(robot.collision_bodies), 4, 4)
    for b, T in zip(robot.collision_bodies, Ts, strict=True):
        assert np.allclose(T, robot.fk(q, b.frame) @ b.T_frame_body)


def test_segment_conflict_names_what_is_hit(robot: RobotModel) -> None:
    w = _free_world(robot)
    q1 = Q_A + np.array([0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert w.segment_conflict(Q_A, q1, 0.02) is None
    w.set_vine_points(robot.fk((Q_A + q1) / 2, "spherical_wrist_1_link")[:3, 3][None])
    msg = w.segment_conflict(Q_A, q1, 0.02)
    assert msg is not None and "touches vine:0" in msg and not w.segment_valid(Q_A, q1, 0.02)
    beyond = Q_A.copy()
    beyond[1] = robot.upper[1] + 0.1
    assert _free_world(robot).segment_conflict(Q_A, beyond, 0.02) == "joint limits"


def test_clearance(robot: RobotModel) -> None:
    w = CollisionWorld(robot)
    T = robot.fk(Q_A, "shears_tcp")
    w.set_vine_points((T[:3, 3] + 0.25 * T[:3, 2])[None])  # 25 cm ahead of the blades
    c = w.clearance(Q_A)
    # the nearest body is the shears' head, its flat front at the pivot, 2.5 cm behind the blade centre (jaws excepted);
    # the vine sphere (at the point: it is its voxel's centroid) has half a 6 mm voxel plus 2 mm of padding, 5 mm
    sh = robot.config.shears
    assert abs(c - (0.25 + sh.tcp_offset_m - sh.pivot_z_m - 0.005)) < 0.004, c
    w.set_vine_points((robot.fk(Q_A, "forearm_link")[:3, 3])[None])
    assert w.clearance(Q_A) <= 0.0


# ---------------------------------------------------------------------------------------------- planners
def _ctx(robot: RobotModel, world: CollisionWorld, **planner_cfg) -> PlanContext:
    cfg = PlanningConfig()
    for k, v in planner_cfg.items():
        setattr(cfg.planners, k, v)
    return PlanContext(robot, world, cfg, np.random.default_rng(0))


def test_joint_interpolation_plans_and_reports_collisions(robot: RobotModel) -> None:
    w = _free_world(robot)
    ctx = _ctx(robot, w)
    q1 = Q_A + np.array([0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    r = JointInterpolationPlanner().plan(ctx, Q_A, Goal(q=q1))
    assert r.ok and np.allclose(r.trajectory.q[-1], q1) and np.allclose(r.trajectory.q[0], Q_A)
    mid = (Q_A + q1) / 2
    w.set_vine_points(robot.fk(mid, "spherical_wrist_1_link")[:3, 3][None])
    r = JointInterpolationPlanner().plan(ctx, Q_A, Goal(q=q1))
    assert not r.ok and r.reason == FailureReason.COLLISION and r.trajectory is None
    bad = q1.copy()
    bad[1] = 3.0
    assert JointInterpolationPlanner().plan(ctx, Q_A, Goal(q=bad)).reason == FailureReason.LIMITS


def test_cartesian_goes_straight_and_reports_the_fraction(robot: RobotModel) -> None:
    w = CollisionWorld(robot)
    ctx = _ctx(robot, w)
    T0 = robot.fk(Q_A, "shears_tcp")
    T1 = T0.copy()
    T1[:3, 3] += 0.12 * T0[:3, 2]
    r = CartesianPlanner().plan(ctx, Q_A, Goal(T=T1))
    assert r.ok and r.info["fraction"] == 1.0
    pts = np.array([robot.fk(q, "shears_tcp")[:3, 3] for q in r.trajectory.q])
    d = T1[:3, 3] - T0[:3, 3]
    off = np.linalg.norm(np.cross(pts - T0[:3, 3], d / np.linalg.norm(d)), axis=1)
    assert off.max() < 2e-3
    far = T0.copy()
    far[:3, 3] += 1.5 * T0[:3, 2]
    r = CartesianPlanner().plan(ctx, Q_A, Goal(T=far))
    assert r.reason == FailureReason.CARTESIAN_INCOMPLETE and 0.0 < r.info["fraction"] < 1.0


def test_sampling_goes_around_what_joint_interpolation_hits(robot: RobotModel) -> None:
    w = _free_world(robot)
    q1 = Q_A + np.array([1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    mids = [Q_A + (q1 - Q_A) * f for f in (0.4, 0.5, 0.6)]
    w.set_vine_points(np.array([robot.fk(m, "spherical_wrist_1_link")[:3, 3] for m in mids]))
    ctx = _ctx(robot, w, sampling_time_s=2.0)
    assert JointInterpolationPlanner().plan(ctx, Q_A, Goal(q=q1)).reason == FailureReason.COLLISION
    r = SamplingPlanner().plan(ctx, Q_A, Goal(q=q1))
    assert r.ok
    rep = validate_trajectory(robot, r.trajectory, Q_A, w, 0.01)
    assert rep.ok, rep.message
    assert 0 < r.info["iterations"] <= ctx.cfg.planners.sampling_iterations
    again = SamplingPlanner().plan(_ctx(robot, w, sampling_time_s=2.0), Q_A, Goal(q=q1))  # same generator seed
    assert np.array_equal(again.trajectory.q, r.trajectory.q)
    ctx_short = _ctx(robot, w, sampling_iterations=1)  # no iterations to go around the obstacle
    starved = SamplingPlanner().plan(ctx_short, Q_A, Goal(q=q1))
    assert not starved.ok and starved.reason == FailureReason.TIMEOUT and starved.info["iterations"] == 2
    capped = SamplingPlanner().plan(_ctx(robot, w, sampling_time_s=1e-7), Q_A, Goal(q=q1))  # the wall-time net
    assert not capped.ok and capped.reason == FailureReason.TIMEOUT


def test_ik_failure_reason_for_unreachable_pose_goal(robot: RobotModel) -> None:
    ctx = _ctx(robot, _free_world(robot))
    T = np.eye(4)
    T[:3, 3] = [1.6, 0.0, 0.4]
    assert JointInterpolationPlanner().plan(ctx, Q_A, Goal(T=T)).reason == FailureReason.IK
    with pytest.raises(ValueError, match="q_start"):
        JointInterpolationPlanner().plan(ctx, np.full(7, np.nan), Goal(q=Q_A))
    with pytest.raises(ValueError, match="exactly one"):
        Goal()


def test_fallbacks_and_alternatives(robot: RobotModel) -> None:
    w = _free_world(robot)
    ctx = _ctx(robot, w)
    T0 = robot.fk(Q_A, "shears_tcp")
    T1 = T0.copy()
    T1[:3, 3] += 0.10 * T0[:3, 2]
    r = fallbacks([CartesianPlanner(), JointInterpolationPlanner()]).plan(ctx, Q_A, Goal(T=T1))
    assert r.ok and r.planner == "cartesian" and r.info["tried"] == ["cartesian"]
    far = T0.copy()
    far[:3, 3] += 1.5 * T0[:3, 2]
    r = fallbacks([CartesianPlanner(), JointInterpolationPlanner()]).plan(ctx, Q_A, Goal(T=far))
    assert not r.ok and set(r.info["failures"]) == {"cartesian", "joint"}
    alt = alternatives([CartesianPlanner(), JointInterpolationPlanner()], cost="path_length").plan(ctx, Q_A, Goal(T=T1))
    assert alt.ok and alt.info["costs"]["cartesian"] <= alt.info["costs"]["joint"] + 1e-9 or alt.planner == "joint"
    assert alt.cost == min(alt.info["costs"].values())
    dur = alternatives([CartesianPlanner(), JointInterpolationPlanner()], cost="duration").plan(ctx, Q_A, Goal(T=T1))
    assert dur.cost == pytest.approx(dur.trajectory.duration)
    with pytest.raises(ValueError, match="at least one"):
        fallbacks([])
    with pytest.raises(ValueError, match="unknown cost"):
        alternatives([CartesianPlanner()], cost="beauty")


# ---------------------------------------------------------------------------------------------- cut poses
def test_cut_pose_candidates_straddle_and_never_come_from_behind() -> None:
    into = np.array([1.0, 0.0, 0.0])
    cands = cut_pose_candidates(np.array([0.4, 0.0, 0.5]), np.array([0.0, 0.1, 1.0]), into)
    assert len(cands) > 50
    a = np.array([0.0, 0.1, 1.0]) / np.linalg.norm([0.0, 0.1, 1.0])
    for c in cands:
        y, z = c.T[:3, 1], c.T[:3, 2]
        assert np.degrees(np.arccos(min(1.0, abs(y @ a)))) <= 50.0 + 1e-6
        assert z @ into >= np.cos(np.radians(80.0)) - 1e-9
        assert np.allclose(c.T[:3, :3] @ c.T[:3, :3].T, np.eye(3), atol=1e-9)
    assert [c.score for c in cands] == sorted(c.score for c in cands)
    assert cands[0].yaw_deg == 0 and cands[0].pitch_deg == 0 and not cands[0].flipped
    with pytest.raises(ValueError, match="axis"):
        cut_pose_candidates(np.zeros(3), np.zeros(3), into)


# ---------------------------------------------------------------------------------------------- timing + validator
def test_toppra_respects_limits_and_is_near_optimal(robot: RobotModel) -> None:
    path = np.linspace(robot.named("detect"), robot.named("home"), 25)
    path[:, 2] += 0.3 * np.sin(np.linspace(0, np.pi, 25))
    tr = toppra_trajectory(robot, path)
    v, a = sampled_extremes(tr)
    assert np.all(v <= robot.vmax * (1 + 1e-6)) and np.all(a <= robot.amax * (1 + 1e-6))
    assert tr.duration / toppra_optimal_duration(robot, path) < 1.10
    assert validate_trajectory(robot, tr, path[0]).ok


def test_ruckig_moves_straight_and_stops_smoothly(robot: RobotModel) -> None:
    q0, q1 = robot.named("fold"), robot.named("detect")
    tr = ptp_trajectory(robot, q0, q1)
    u = (q1 - q0) / np.linalg.norm(q1 - q0)
    dev = (tr.q - q0) - np.outer((tr.q - q0) @ u, u)
    assert np.abs(dev).max() < 1e-9
    assert validate_trajectory(robot, tr, q0).ok
    mid = len(tr.t) // 2
    stop = smooth_stop(robot, tr.q[mid], tr.qd[mid], tr.qdd[mid])
    assert np.allclose(stop.qd[-1], 0.0, atol=1e-9)
    assert np.all(np.abs(stop.qdd) <= robot.amax * 1.0001)


def test_validator_catches_each_problem(robot: RobotModel) -> None:
    q0 = robot.named("detect")
    tr = ptp_trajectory(robot, q0, q0 + 0.5)
    assert validate_trajectory(robot, tr, q0).ok
    assert validate_trajectory(robot, tr, q0 + 0.1).reason == FailureReason.LIMITS  # wrong start
    fast = JointTrajectory(tr.t * 0.5, tr.q, tr.qd * 2, tr.qdd * 4)
    assert "velocity" in validate_trajectory(robot, fast, q0).message
    lie = JointTrajectory(tr.t * 0.5, tr.q, tr.qd, tr.qdd)  # qd does not match q
    assert validate_trajectory(robot, lie, q0).reason == FailureReason.LIMITS
    w = CollisionWorld(robot)
    mid = tr.q[len(tr.q) // 2]
    w.set_vine_points(robot.fk(mid, "forearm_link")[:3, 3][None])
    rep = validate_trajectory(robot, tr, q0, w)
    assert rep.reason == FailureReason.COLLISION and rep.contacts
    n = len(tr.t)
    moving_end = JointTrajectory(tr.t[: n // 2], tr.q[: n // 2], tr.qd[: n // 2], tr.qdd[: n // 2])
    assert "rest" in validate_trajectory(robot, moving_end, q0).message


def test_collision_config_is_used(robot: RobotModel) -> None:
    coarse = CollisionWorld(robot, CollisionConfig(voxel_m=0.05))
    fine = CollisionWorld(robot, CollisionConfig(voxel_m=0.005))
    pts = np.random.default_rng(0).uniform(-0.1, 0.1, (500, 3)) + [0.5, 0.0, 0.5]
    assert coarse.set_vine_points(pts) < fine.set_vine_points(pts)


def test_the_planner_lets_a_jaw_touch_wood_near_the_cut_lightly_and_nowhere_else(robot: RobotModel) -> None:
    """The touch rule with the planner's margins: a vine sphere whose centre (a perceived surface point) lies outside
    the blade's outer face by the margin less the touch depth, near the cut, is a touch; 3 mm inside it, or with the
    blade centre 5 cm from the cut, or in strict mode, a collision."""
    from planning.config import RobotConfig, TouchConfig

    def world(depth_m: float, cut_offset_m: float = 0.0, strict: bool = False) -> tuple[CollisionWorld, np.ndarray]:
        r = robot if not strict else RobotModel(RobotConfig(shears=robot.config.shears.model_copy(
            update={"touch": TouchConfig(strict=True)})))
        body, T = next((b, T) for b, T in r.body_poses(Q_A) if b.name == "shears_blade_1")
        centre = T[:3, 3] + (body.dims[0] / 2.0 - depth_m) * T[:3, 0]
        w = CollisionWorld(r)
        w.set_vine_points(centre[None])
        tcp = r.fk(Q_A, "shears_tcp")
        w.set_allowed([tcp[:3, 3] + cut_offset_m * tcp[:3, 1]])
        return w, centre

    touch = robot.config.shears.touch.max_depth_m - CollisionConfig().touch_margin_m  # how deep a centre may lie
    w, _ = world(touch - 0.0002)
    assert w.contacts(Q_A) == []
    w, _ = world(touch + 0.0005)
    assert [b for b, _ in w.contacts(Q_A)] == ["shears_blade_1"]
    w, _ = world(0.003)
    assert [b for b, _ in w.contacts(Q_A)] == ["shears_blade_1"]
    w, _ = world(touch - 0.0002, cut_offset_m=0.05)
    assert [b for b, _ in w.contacts(Q_A)] == ["shears_blade_1"]
    w, _ = world(touch - 0.0002, strict=True)
    assert [b for b, _ in w.contacts(Q_A)] == ["shears_blade_1"]
    w.set_allowed(None)
    assert w.contacts(Q_A) != []


def test_a_path_near_a_cut_moves_the_blade_centre_at_the_engagement_speed(robot: RobotModel) -> None:
    from planning.timing import SlowZone, toppra_trajectory, zone_speed

    q0, q1 = robot.named("detect"), robot.named("home")
    path = np.linspace(q0, q1, 12)
    fast = toppra_trajectory(robot, path)
    for radius in (0.04, 0.3):  # the zone's cap holds from where the path enters it, not only at toppra's grid points
        zone = SlowZone(robot.fk(q1, "shears_tcp")[:3, 3][None, :], radius, 0.1)
        slow = toppra_trajectory(robot, path, slow=zone)
        assert zone_speed(robot, fast, zone) > 0.2
        assert 0.08 < zone_speed(robot, slow, zone) <= 0.1
        # only the zone is slow: within 15 % of toppra's optimum under the same cap
        assert fast.duration < slow.duration < 1.15 * toppra_optimal_duration(robot, path, zone)


def test_a_jaw_sliding_off_a_cut_may_brush_the_padding_of_wood_it_lay_against_not_the_wood(robot: RobotModel) -> None:
    """On a cut, a vine sphere lies in the opening against the blade's inner face, its centre just over the planner's
    touch margin off it, 1.5 cm behind the blade centre; backing 4.5 cm off along the tool axis (past the engage
    radius), the blade slides along it: counted without the cut's anchor, brushed with it. A sphere whose centre
    lies 1 mm inside the blade is counted either way (the referee would see the wood)."""
    from planning.cut_poses import translate_along_tool

    T = robot.fk(Q_A, "shears_tcp")
    r = IKSolver(robot).solve_from(translate_along_tool(T, -0.045), Q_A)
    assert r.ok
    inner = robot.config.shears.opening_m / 2.0
    cfg = CollisionConfig(touch_margin_m=0.004)  # below the spheres' 5 mm radius: a sphere just past it still reaches the blade
    for off_m, brushed in ((cfg.touch_margin_m + 0.0005, True), (-0.001, False)):
        centre = T[:3, 3] + (inner - off_m) * T[:3, 0] - 0.015 * T[:3, 2]
        w = CollisionWorld(robot, cfg)
        w.set_vine_points(centre[None, :])
        w.set_allowed([T[:3, 3]])
        assert (w.contacts(Q_A) == []) == brushed  # on the cut: a touch, or (1 mm in) too deep
        assert [b for b, _ in w.contacts(r.q)] == ["shears_blade_2"]
        w.exempt_start(Q_A)
        assert (w.contacts(r.q) == []) == brushed, off_m


def test_a_tool_the_pre_check_finds_in_collision_is_in_collision_at_every_ik_solution(robot: RobotModel) -> None:
    """``tool_surely_collides`` is what lets the cut-pose search drop a candidate before IK, so it must never drop one
    the search would have kept: around a cane (spheres through the shears at some poses, clear of them at others),
    no IK solution from any seed of a pose it calls blocked is valid; it calls some blocked and some not; a motor
    body in a box is blocked, and not once the start exemption forgives that box."""
    import math

    from core.frames import SHEARS_TCP

    rng = np.random.default_rng(3)
    ik = IKSolver(robot)
    slack_p, slack_o = ik.cfg.position_tolerance_m, math.radians(ik.cfg.orientation_tolerance_deg)
    T0 = robot.fk(Q_A, SHEARS_TCP)
    w = CollisionWorld(robot)
    w.set_vine_points(T0[:3, 3] + np.linspace(-0.08, 0.08, 120)[:, None] * T0[:3, 1] + rng.normal(0, 0.003, (120, 3)))
    w.set_allowed([T0[:3, 3]])
    verdicts, solutions = [], 0
    for _ in range(30):
        v = rng.normal(size=3)
        T = np.eye(4)  # a pose near the cane: the jaws round it, or the shears turned into it
        T[:3, :3] = pin.exp3(v / np.linalg.norm(v) * rng.uniform(0, 0.6)) @ T0[:3, :3]
        T[:3, 3] = T0[:3, 3] + rng.normal(0, 0.01, 3)
        blocked = w.tool_surely_collides(T, slack_p, slack_o)
        verdicts.append(blocked)
        if blocked:
            sols = ik.solve(T, Q_A, rng=rng, seeds=8, all_solutions=True)
            solutions += len(sols)
            assert not any(w.is_valid(q) for q in sols), "a pose the pre-check dropped has a valid IK solution"
    assert any(verdicts) and not all(verdicts) and solutions > 0

    boxed = CollisionWorld(robot)
    head = next(T for b, T in robot.body_poses(Q_A) if b.name == "shears_head")
    boxed.add_box("crate", head, (0.03, 0.02, 0.03))
    assert boxed.tool_surely_collides(T0, slack_p, slack_o)
    boxed.exempt_start(Q_A)
    assert not boxed.tool_surely_collides(T0, slack_p, slack_o)
