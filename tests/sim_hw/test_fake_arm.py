from __future__ import annotations

import numpy as np
import pytest

from hardware.interfaces import HardwareError, MotionStatus
from planning.timing import ptp_trajectory
from planning.types import JointTrajectory
from tests.simtools import run_until_done, small_sim


def _linear(q0: np.ndarray, q1: np.ndarray, duration: float, n: int = 50) -> JointTrajectory:
    t = np.linspace(0, duration, n)
    q = q0 + (q1 - q0) * (t / duration)[:, None]
    qd = np.tile((q1 - q0) / duration, (n, 1))
    return JointTrajectory(t, q, qd, np.zeros_like(q))


def test_follows_a_timed_trajectory_without_violations() -> None:
    sim = small_sim()
    traj = ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("detect"))
    m = sim.arm.execute(traj)
    assert m.status() == MotionStatus.RUNNING
    run_until_done(sim, m)
    assert m.status() == MotionStatus.SUCCEEDED and m.progress() == 1.0
    assert np.allclose(sim.arm.q, sim.robot.named("detect"), atol=1e-6)
    assert sim.clock.now() == pytest.approx(traj.duration, abs=0.06)
    assert sim.arm.violations == [] and sim.world.collisions == []
    assert np.all(sim.arm.joint_state().qd == 0)


def test_records_velocity_acceleration_and_position_violations() -> None:
    sim = small_sim()
    q0 = sim.arm.q.copy()
    q1 = q0.copy()
    q1[0] += 1.0
    run_until_done(sim, sim.arm.execute(_linear(q0, q1, 0.3)))  # 3.3 rad/s, instant start
    kinds = {(v.joint, v.kind) for v in sim.arm.violations}
    assert ("joint_1", "velocity") in kinds and ("joint_1", "acceleration") in kinds
    v = next(v for v in sim.arm.violations if v.kind == "velocity")
    assert v.value == pytest.approx(1.0 / 0.3, rel=0.05) and v.limit == pytest.approx(1.3963)
    q2 = sim.arm.q.copy()
    q2[1] = 2.35  # beyond the +-2.24 rad URDF limit of joint_2
    with pytest.raises(ValueError, match="q1: outside the joint limits"):
        ptp_trajectory(sim.robot, sim.arm.q, q2)  # the timing layer refuses it; the fake referees the rest
    run_until_done(sim, sim.arm.execute(_linear(sim.arm.q, q2, 4.0)))
    assert any(v.joint == "joint_2" and v.kind == "position" for v in sim.arm.violations)


def test_records_collisions_with_the_vine() -> None:
    sim = small_sim()
    m = sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("home")))  # home reaches into the row
    run_until_done(sim, m)
    obstacles = {c.obstacle for c in sim.world.collisions}
    assert any(o.startswith("organ:") for o in obstacles), obstacles


def test_bad_trajectories_are_refused_and_command_nothing() -> None:
    sim = small_sim()
    q_before = sim.arm.q.copy()
    far = _linear(q_before + 0.3, q_before + 0.5, 1.0)
    with pytest.raises(ValueError, match=r"trajectory.q\[0\]: starts 0.300 rad away"):
        sim.arm.execute(far)
    with pytest.raises(ValueError, match="trajectory.q: contains non-finite"):
        bad = np.tile(q_before, (3, 1))
        bad[1, 2] = np.nan
        JointTrajectory(np.array([0.0, 0.5, 1.0]), bad, np.zeros_like(bad), np.zeros_like(bad))
    with pytest.raises(ValueError, match="strictly increasing"):
        JointTrajectory(np.array([0.0, 0.5, 0.5]), np.tile(q_before, (3, 1)), np.zeros((3, 7)), np.zeros((3, 7)))
    with pytest.raises(ValueError, match="expected a JointTrajectory"):
        sim.arm.execute({"q": [q_before]})  # type: ignore[arg-type]
    sim.clock.advance(1.0)
    assert np.array_equal(sim.arm.q, q_before) and sim.arm.motions == []


def test_cancel_stops_smoothly_and_busy_arm_refuses() -> None:
    sim = small_sim()
    m = sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("detect")))
    sim.clock.advance(0.5)
    with pytest.raises(HardwareError, match="another motion"):
        sim.arm.execute(ptp_trajectory(sim.robot, sim.arm.q, sim.robot.named("fold")))
    speed = np.abs(sim.arm.qd).max()
    assert speed > 0.1
    m.cancel()
    sim.clock.advance(0.01)
    assert m.status() == MotionStatus.STOPPING
    qds = []
    while not m.status().done:
        sim.clock.advance(0.01)
        qds.append(sim.arm.qd.copy())
    assert m.status() == MotionStatus.CANCELLED and m.error is None
    assert np.all(sim.arm.qd == 0)
    acc = np.abs(np.diff(np.array(qds), axis=0)).max() / 0.01
    assert acc <= 8.6 * 1.05
    assert 0.0 < m.progress() < 1.0


def test_an_aborted_curved_motion_stops_on_its_own_path_within_the_limits() -> None:
    from sim_hw.faults import FaultPlan

    sim = small_sim()
    sim.arm.faults = FaultPlan.parse(["exec_abort@n=1,at=0.4"])
    q0, q1 = sim.arm.q.copy(), sim.robot.named("detect")
    # a curved joint path (a bow through a third configuration), timed time-optimally: mid-motion, its acceleration is
    # large and the path bends, where a joint-wise stop would run on along the tangent
    mid = (q0 + q1) / 2 + np.array([0.5, 0.0, 0.4, 0.0, 0.5, 0.0, 0.0])
    from planning.timing import toppra_trajectory

    legs = [q0 + (mid - q0) * k for k in np.linspace(0, 1, 20)] + [mid + (q1 - mid) * k for k in np.linspace(0, 1, 20)[1:]]
    traj = toppra_trajectory(sim.robot, np.vstack(legs))
    m = sim.arm.execute(traj)
    qs = []
    while not m.status().done:
        sim.clock.advance(0.01)
        qs.append(sim.arm.q.copy())
    assert m.status() == MotionStatus.ABORTED and m.error == "injected abort"
    assert np.all(sim.arm.qd == 0) and sim.arm.violations == []
    dense = np.vstack([traj.sample(t)[0] for t in np.linspace(0.0, traj.duration, 2000)])
    off = max(float(np.min(np.max(np.abs(dense - q), axis=1))) for q in qs)
    assert off < 0.002  # rad, on the path (its samples are about 1e-3 apart); a joint-wise stop strays 6e-3 here
    assert 0.35 < m.progress() < 1.0 and not np.allclose(sim.arm.q, q1, atol=1e-3)  # stopped part-way


def _cane_against_blade(depth_m: float, robot=None, touch=None):
    """A world with a 3 mm-radius cane, 8 mm long, lying along the blade's middle box against its outer face,
    ``depth_m`` into it, 2.2 cm from the blade centre; the configuration and the world."""
    from planning.robot_model import RobotModel
    from sim_hw.vine import Organ, Vine
    from sim_hw.world import SimWorld

    robot = robot or RobotModel()
    q = np.array([0.0, 0.5, 0.0, 1.5, 0.0, 1.0, 0.0])
    probe = SimWorld(Vine("probe", {}), robot)
    body, pose = next((b, p) for b, p in robot.body_poses(q) if b.name == "shears_blade_1")
    T = probe.T_world_base @ pose
    half = np.asarray(body.dims) / 2.0
    r = 0.003
    x = half[0] + r - depth_m
    pts = np.array([T[:3, 3] + x * T[:3, 0] + z * T[:3, 2] for z in (-0.004, 0.004)])
    return q, SimWorld(Vine("v", {1: Organ(1, "cane", pts, np.array([r, r]))}), robot, touch=touch)


def test_the_referee_counts_a_light_slow_jaw_contact_near_the_close_as_a_touch() -> None:
    """shears.md section 2: 1 mm of overlap, the arm still, then the blades close there: a touch of that cut, with its
    depth measured on the true organ; no collision."""
    q, w = _cane_against_blade(0.001)
    assert w.check_collisions(q, 1.0, 7, np.zeros(7)) == []
    assert w.collisions == [] and w.touches == []  # waiting for the close
    w.close_shears(q, 1.5)
    assert [(t.cut, t.body, t.obstacle) for t in w.touches] == [(0, "shears_blade_1", "organ:1:cane")]
    assert w.touches[0].depth_m == pytest.approx(0.001, abs=2e-4)
    assert w.settle() == [] and w.collisions == []
    assert w.touch_summary()["per_cut"] == {"0": {"touches": 1, "deepest_mm": pytest.approx(1.0, abs=0.2)}}
    # on the way off the cut, within 4 cm of it, a touch of the same cut at once
    assert w.check_collisions(q, 2.0, 8, np.zeros(7)) == [] and len(w.touches) == 1 and not w._pending
    # once the blade centre has left the cut's 4 cm, coming back is a new engagement: it waits for a close
    w.check_collisions(q + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0]), 3.0, 9, np.zeros(7))
    assert w.check_collisions(q, 4.0, 10, np.zeros(7)) == [] and len(w._pending) == 1


def test_the_referee_measures_a_cane_end_pressed_on_a_blade_by_its_flat_face() -> None:
    """A cane's end is flat, as the mesh draws it: 1 mm of its end face pressed into the blade's outer face is 1 mm of
    overlap, a touch once the blades close, not the 4 mm a sphere round its last axis point would count."""
    from planning.robot_model import RobotModel
    from sim_hw.vine import Organ, Vine
    from sim_hw.world import SimWorld

    robot = RobotModel()
    q = np.array([0.0, 0.5, 0.0, 1.5, 0.0, 1.0, 0.0])
    probe = SimWorld(Vine("probe", {}), robot)
    body, pose = next((b, p) for b, p in robot.body_poses(q) if b.name == "shears_blade_1")
    T = probe.T_world_base @ pose
    half = np.asarray(body.dims) / 2.0
    pts = np.array([T[:3, 3] + x * T[:3, 0] for x in (half[0] - 0.001, half[0] + 0.02)])  # along the face's normal
    w = SimWorld(Vine("v", {1: Organ(1, "cane", pts, np.array([0.003, 0.003]))}), robot)
    assert w.check_collisions(q, 1.0, 7, np.zeros(7)) == []
    w.close_shears(q, 1.5)
    assert w.collisions == [] and [t.body for t in w.touches] == ["shears_blade_1"]
    assert w.touches[0].depth_m == pytest.approx(0.001, abs=2e-4)


def test_an_organs_solid_is_a_tube_with_flat_ends() -> None:
    """OrganSolid: lateral overlap, end-face overlap, wood through the box and a stub shorter than its diameter,
    against a 3 mm x 20 mm x 20 mm box."""
    from sim_hw.world import OrganSolid

    half = np.array([0.0015, 0.01, 0.01])
    box = np.eye(4)

    def depth(a, b, r=0.003):
        return OrganSolid(np.array([a, b], float), np.array([r, r])).depth_in_box(box, half)

    assert depth([0.0035, 0.0, -0.02], [0.0035, 0.0, 0.02]) == pytest.approx(0.001, abs=2e-4)  # along the face
    assert depth([0.0005, 0.0, 0.0], [0.03, 0.0, 0.0]) == pytest.approx(0.001, abs=2e-4)  # its end face on the face
    assert depth([0.0025, 0.0, 0.0], [0.03, 0.0, 0.0]) == 0.0  # its end 1 mm off the face: apart
    assert depth([0.0, 0.0, -0.02], [0.0, 0.0, 0.02]) > 0.003  # through the box: deeper than its radius
    assert depth([0.0, 0.0, 0.0104], [0.0, 0.0, 0.03]) == 0.0  # its end beyond the box's edge, in line: apart
    # a cut's stub, 5 mm long and 6 mm in radius, its face 1 mm into the box: no sphere round its middle
    assert depth([0.0005, 0.0, 0.0], [0.0055, 0.0, 0.0], r=0.006) == pytest.approx(0.001, abs=2e-4)


def test_the_referee_counts_a_deep_fast_far_or_strict_jaw_contact_as_a_collision() -> None:
    from planning.config import TouchConfig

    q, deep = _cane_against_blade(0.003)
    ev = deep.check_collisions(q, 1.0, 7, np.zeros(7))
    assert [(e.body, e.why) for e in ev] == [("shears_blade_1", "deeper")] and ev[0].depth_m == pytest.approx(0.003, abs=2e-4)
    q, fast = _cane_against_blade(0.001)
    qd = np.zeros(7)
    qd[0] = 1.0  # joint_1 at 1 rad/s swings the blades at far more than 0.10 m/s
    assert [e.why for e in fast.check_collisions(q, 1.0, 7, qd)] == ["too fast"]
    q, far = _cane_against_blade(0.001)
    assert far.check_collisions(q, 1.0, 7, np.zeros(7)) == []
    far.close_shears(q + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0]), 1.5)  # the blades close elsewhere
    assert [e.why for e in far.collisions] == ["away from a cut"] and far.touches == []
    q, never = _cane_against_blade(0.001)
    never.check_collisions(q, 1.0, 7, np.zeros(7))
    assert [e.why for e in never.settle()] == ["away from a cut"]  # no close ever came
    q, strict = _cane_against_blade(0.001, touch=TouchConfig(strict=True))
    assert [e.why for e in strict.check_collisions(q, 1.0, 7, np.zeros(7))] == ["strict"]
    assert ("shears_blade_1", "organ:1:cane") in strict.contacts(q) and deep.contacts(q) != []
    assert far.contacts(q) == []  # a touch's depth is allowed wherever the arm is; where it is engaged decides

