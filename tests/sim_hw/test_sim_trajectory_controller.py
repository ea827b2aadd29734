"""The simulator's joint_trajectory_controller follows Jazzy's rules: an empty trajectory is refused, one stamped
ahead starts at its stamp, a continuous joint's positions are taken on the turn nearest the arm. Driven without
DDS: the messages go straight to the node's callback and the simulator is stepped as its thread steps it."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.interfaces import MotionStatus
from hardware.ros2.convert import trajectory_to_msg, wrap_pi
from planning.timing import ptp_trajectory
from tests.ros2_helpers import ros_config, small_sim_config


@pytest.fixture()
def nodes():
    from sim_hw.ros_nodes import SimRobotNodes

    return SimRobotNodes(small_sim_config(), None, ros_config())  # not started: no DDS


def _step(nodes, seconds: float) -> None:
    for _ in range(int(round(seconds / nodes.step_s))):
        with nodes.lock:
            nodes._apply_pending()
            nodes.sim.clock.advance(nodes.step_s)


def _send(nodes, traj, stamp_s: float = 0.0) -> None:
    nodes._on_trajectory(trajectory_to_msg(traj, nodes.names, stamp_s))


def test_an_empty_trajectory_is_refused_and_the_motion_goes_on(nodes) -> None:
    from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg

    arm = nodes.arm
    goal = nodes.sim.robot.named("detect")
    _send(nodes, ptp_trajectory(nodes.sim.robot, arm.q, goal))
    _step(nodes, 0.3)
    motion = arm.motion
    assert motion is not None and motion.status() == MotionStatus.RUNNING
    empty = JointTrajectoryMsg()
    empty.joint_names = list(nodes.names)
    nodes._on_trajectory(empty)
    _step(nodes, 0.1)
    assert motion.status() == MotionStatus.RUNNING and nodes.stats["rejected"] == 1
    assert nodes.events[-1]["reason"] == "empty"
    _step(nodes, motion.trajectory.duration)
    assert motion.status() == MotionStatus.SUCCEEDED and np.allclose(arm.q, goal, atol=1e-6)


def test_a_trajectory_stamped_ahead_starts_at_its_stamp(nodes) -> None:
    arm = nodes.arm
    q0 = arm.q.copy()
    traj = ptp_trajectory(nodes.sim.robot, q0, nodes.sim.robot.named("detect"))
    _send(nodes, traj, stamp_s=nodes.sim.clock.now() + 0.5)
    _step(nodes, 0.45)
    assert arm.motion is None and np.array_equal(arm.q, q0)  # held: nothing moved before the stamp
    _step(nodes, 0.2)
    assert arm.motion is not None and arm.motion.status() == MotionStatus.RUNNING
    assert arm.motion.t0 == pytest.approx(0.5, abs=nodes.step_s + 1e-9)


def test_the_published_state_of_a_continuous_joint_past_pi_can_be_echoed_back(nodes) -> None:
    """joint_3 unwrapped past pi is published wrapped (2 pi less); a trajectory written from that state moves it
    the short way from where it is, not a full turn."""
    arm, robot = nodes.arm, nodes.sim.robot
    q_start = robot.named("detect").copy()
    q_start[2] = np.pi + 0.2
    arm.q = q_start.copy()
    published = np.where(nodes.wrap_mask, wrap_pi(arm.q), arm.q)
    assert published[2] == pytest.approx(0.2 - np.pi)
    target = published.copy()
    target[2] += 0.1  # a small move, written in the published (wrapped) angles
    _send(nodes, ptp_trajectory(robot, published, target))
    _step(nodes, 0.02)
    motion = arm.motion
    assert motion is not None and nodes.stats["rejected"] == 0
    peak = 0.0
    for _ in range(400):
        _step(nodes, 0.01)
        peak = max(peak, float(np.max(np.abs(arm.qd))))
        if motion.status().done:
            break
    assert motion.status() == MotionStatus.SUCCEEDED
    assert arm.q[2] == pytest.approx(np.pi + 0.3, abs=1e-6) and peak <= robot.vmax.max()
