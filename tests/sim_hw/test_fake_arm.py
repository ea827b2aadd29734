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


def test_the_referee_counts_wood_inside_a_jaw_beyond_the_allowance_whatever_points_fcl_reports() -> None:
    from planning.robot_model import RobotModel
    from sim_hw.vine import Organ, Vine
    from sim_hw.world import SimWorld

    robot = RobotModel()
    q = np.array([0.0, 0.5, 0.0, 1.5, 0.0, 1.0, 0.0])
    probe = SimWorld(Vine("probe", {}), robot)
    T = probe.T_world(q, "shears_tcp")
    c, x, z = T[:3, 3], T[:3, 0], T[:3, 2]

    def world_with(z_from: float, z_to: float) -> SimWorld:
        # a thin cane lying inside jaw a along its length, from z_from to z_to along the tool axis
        pts = np.array([c + 0.022 * x + z_from * z, c + 0.022 * x + z_to * z])
        return SimWorld(Vine("v", {1: Organ(1, "cane", pts, np.array([0.002, 0.002]))}), robot)

    near = world_with(0.01, -0.012)  # all of it within 2.5 cm of the blade centre: the organ being cut
    assert [o for _, o in near.contacts(q) if o.startswith("organ:")] == []
    far = world_with(0.01, -0.05)  # reaching 5 cm back along the jaw
    assert ("shears_jaw_a", "organ:1:cane") in far.contacts(q)
    jaw = {b.name: p for b, p in robot.body_poses(q)}["shears_jaw_a"]
    T_jaw = far.T_world_base @ jaw
    assert far._jaw_in_wood_beyond("shears_jaw_a", T_jaw, 1, c)
    assert not near._jaw_in_wood_beyond("shears_jaw_a", T_jaw, 1, c)
