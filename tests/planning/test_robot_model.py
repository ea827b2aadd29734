from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planning.config import RobotConfig
from planning.gen3_urdf import gen3_urdf
from planning.robot_model import RobotModel

# Kinova's joint table (shared/reference/gen3.md 1a), copied here independently of planning/gen3_urdf.py.
TABLE = [
    ((0, 0, 0.15643), (3.1416, 2.7629e-18, -4.9305e-36)),
    ((0, 0.005375, -0.12838), (1.5708, 2.1343e-17, -1.1102e-16)),
    ((0, -0.21038, -0.006375), (-1.5708, 1.2326e-32, -2.9122e-16)),
    ((0, 0.006375, -0.21038), (1.5708, -6.6954e-17, -1.6653e-16)),
    ((0, -0.20843, -0.006375), (-1.5708, 2.2204e-16, -6.373e-17)),
    ((0, 0.00017505, -0.10593), (1.5708, 9.2076e-28, -8.2157e-15)),
    ((0, -0.10593, -0.00017505), (-1.5708, -5.5511e-17, 9.6396e-17)),
]
EE = ((0, 0, -0.061525), (3.14159265358979, 1.0994e-32, 0))


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _tf(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rot("z", rpy[2]) @ _rot("y", rpy[1]) @ _rot("x", rpy[0])
    T[:3, 3] = xyz
    return T


def fk_table(q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for (xyz, rpy), qi in zip(TABLE, q, strict=True):
        Rz = np.eye(4)
        Rz[:3, :3] = _rot("z", qi)
        T = T @ _tf(xyz, rpy) @ Rz
    return T @ _tf(*EE)


def fk_dh(q: np.ndarray) -> np.ndarray:
    """Classic DH table of the Gen3 user guide (gen3.md 1c)."""
    alpha = [np.pi, np.pi / 2, np.pi / 2, np.pi / 2, np.pi / 2, np.pi / 2, np.pi / 2, np.pi]
    d = [0, -0.2848, -0.0118, -0.4208, -0.0128, -0.3143, 0, -0.1674]
    theta = [0, q[0], q[1] + np.pi, q[2] + np.pi, q[3] + np.pi, q[4] + np.pi, q[5] + np.pi, q[6] + np.pi]
    T = np.eye(4)
    for a_, d_, t_ in zip(alpha, d, theta, strict=True):
        A = np.eye(4)
        A[:3, :3] = _rot("z", t_) @ _rot("x", a_)
        A[:3, 3] = _rot("z", t_) @ np.array([0, 0, 0]) + np.array([0, 0, d_])
        T = T @ A
    return T


def test_fk_at_zero_matches_kinova(robot: RobotModel) -> None:
    T = robot.fk(np.zeros(7), "end_effector_link")
    assert np.allclose(T[:3, 3], [0.0, -0.02486, 1.18738], atol=1e-5)
    assert np.allclose(T[:3, :3], np.eye(3), atol=1e-4)


def test_fk_agrees_with_product_of_transforms_and_dh(robot: RobotModel) -> None:
    rng = np.random.default_rng(7)
    worst_table = worst_dh = 0.0
    for _ in range(100):
        q = robot.random_configuration(rng)
        T = robot.fk(q, "end_effector_link")
        worst_table = max(worst_table, float(np.linalg.norm(T[:3, 3] - fk_table(q)[:3, 3])))
        worst_dh = max(worst_dh, float(np.linalg.norm(T[:3, 3] - fk_dh(q)[:3, 3])))
        assert np.allclose(T[:3, :3], fk_table(q)[:3, :3], atol=1e-6)
    assert worst_table < 0.5e-3
    assert worst_dh < 0.5e-3


def test_tool_frames_follow_config() -> None:
    cfg = RobotConfig()
    cfg.shears.tcp_offset_m = 0.25
    cfg.hand_eye.xyz_m = (0.01, -0.07, 0.05)
    m = RobotModel(cfg)
    q = np.zeros(7)
    T_ee = m.fk(q, "end_effector_link")
    assert np.allclose(np.linalg.inv(T_ee) @ m.fk(q, "shears_tcp")[:, 3], [0, 0, 0.25, 1], atol=1e-9)
    assert np.allclose(np.linalg.inv(T_ee) @ m.fk(q, "camera_color_optical_frame")[:, 3], [0.01, -0.07, 0.05, 1],
                       atol=1e-9)


def test_jacobian_matches_finite_differences(robot: RobotModel) -> None:
    q = np.array([0.3, 0.4, -0.5, 1.2, 0.2, -0.7, 0.9])
    J = robot.jacobian(q, "shears_tcp")
    eps = 1e-6
    p0 = robot.fk(q, "shears_tcp")[:3, 3]
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = eps
        fd = (robot.fk(q + dq, "shears_tcp")[:3, 3] - p0) / eps
        assert np.allclose(J[:3, j], fd, atol=1e-5)


def test_limits_from_urdf(robot: RobotModel) -> None:
    assert np.allclose(robot.upper[[1, 3, 5]], [2.24, 2.57, 2.09])
    assert np.allclose(robot.vmax, [1.3963] * 4 + [1.2218] * 3)
    assert np.allclose(robot.amax, 8.6)
    assert robot.within_limits(np.zeros(7))
    assert not robot.within_limits(np.array([0, 2.3, 0, 0, 0, 0, 0]))


def test_bad_inputs_name_the_problem(robot: RobotModel) -> None:
    with pytest.raises(ValueError, match="7 joint values"):
        robot.fk(np.zeros(6))
    with pytest.raises(ValueError, match="non-finite"):
        robot.fk(np.array([0, 0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="unknown frame 'gripper'"):
        robot.fk(np.zeros(7), "gripper")
    with pytest.raises(ValueError, match="unknown named configuration"):
        robot.named("dance")


def test_shipped_urdf_is_the_generated_default() -> None:
    shipped = Path(__file__).resolve().parents[2] / "planning" / "urdf" / "gen3_shears.urdf"
    assert shipped.read_text() == gen3_urdf()


def test_collision_bodies_cover_links_and_tool(robot: RobotModel) -> None:
    names = {b.name for b in robot.collision_bodies}
    assert {"shears_body", "shears_head", "shears_blade_0", "shears_hook_2", "d405_body", "forearm_link_capsule"} <= names
    poses = robot.body_poses(np.zeros(7))
    shoulder = next(T for b, T in poses if b.frame == "half_arm_1_link")
    # At q = 0 the arm is straight up: the half_arm_1 capsule centre lies between joint_3 and joint_2 heights.
    assert 0.28 < shoulder[2, 3] < 0.50


def test_the_reach_checks_geometry_comes_from_the_model_and_follows_the_tool() -> None:
    """The shoulder and the wrist-to-blade distance the cut-pose search prunes with are read from the model: Kinova's
    table (joint_2 0.28481 m up, 5.4 mm aside; wrist to flange 0.10593 + 0.061525 m) plus the configured shears."""
    robot = RobotModel()
    assert np.allclose(robot.joint_origin("joint_2"), [0.0, -0.005375, 0.28481], atol=2e-5)
    assert robot.tool_axis_offset("joint_6") == pytest.approx(robot.config.shears.tcp_offset_m + 0.10593 + 0.061525, abs=1e-6)
    longer = RobotConfig()
    longer.shears.tcp_offset_m += 0.05
    assert RobotModel(longer).tool_axis_offset("joint_6") == pytest.approx(robot.tool_axis_offset("joint_6") + 0.05, abs=1e-9)
    with pytest.raises(ValueError, match="unknown joint 'joint_9'"):
        robot.joint_origin("joint_9")
