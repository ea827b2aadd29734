"""The planning scene of the simulated world as the robot could know it: trellis, ground and a vine cloud.

``truth_cloud`` samples the true organ surfaces (what a perfect perception would see); the mission
replaces it with the fused cloud once perception provides one.
"""

from __future__ import annotations

import numpy as np

from planning.collision import CollisionWorld
from planning.config import CollisionConfig
from planning.robot_model import RobotModel
from sim_hw.geometry import tube_surface_points
from sim_hw.vine import Vine
from sim_hw.world import SimWorld, platform_box


def organ_surface_points(vine: Vine, spacing: float = 0.004, kinds: tuple[str, ...] | None = None) -> np.ndarray:
    """Points on every organ's surface (world frame), about ``spacing`` apart."""
    out = [tube_surface_points(o.points, o.radii, spacing) for o in vine.organs.values()
           if kinds is None or o.kind in kinds]
    return np.vstack(out) if out else np.zeros((0, 3))


def to_base(world: SimWorld, points_world: np.ndarray) -> np.ndarray:
    T = np.linalg.inv(world.T_world_base)
    return points_world @ T[:3, :3].T + T[:3, 3]


def planning_world(world: SimWorld, robot: RobotModel, cfg: CollisionConfig | None = None,
                   vine_points_world: np.ndarray | None = None, keepout: bool = False) -> CollisionWorld:
    """A CollisionWorld in base_link with the ground, the wire, the posts and the vine cloud; with ``keepout`` (a
    perceived scene's static world) and ``cfg.row_keepout``, the row keep-out under the wire too."""
    cw = CollisionWorld(robot, cfg)
    Tb = np.linalg.inv(world.T_world_base)
    ground_z = float((Tb @ np.array([0.0, 0.0, 0.0, 1.0]))[2])
    cw.add_ground(ground_z)
    s = world.vine.structures
    p0 = (Tb @ np.array([s.wire_x[0], 0.0, s.wire_height, 1.0]))[:3]
    p1 = (Tb @ np.array([s.wire_x[1], 0.0, s.wire_height, 1.0]))[:3]
    cw.add_wire(p0, p1, max(s.wire_radius, 0.002))
    if keepout and cw.cfg.row_keepout:
        cw.add_row_keepout(p0, p1, ground_z)
    for x in s.post_x:
        T = np.eye(4)
        T[:3, 3] = [x, 0.0, s.post_height / 2]
        cw.add_box("post", Tb @ T, (s.post_size, s.post_size, s.post_height), kind="post")
    # The platform under the base (the arm must not hit it either; base_link and the shoulder sit on it and
    # are not checked against the world).
    T_box, size = platform_box(world.T_world_base)
    cw.add_box("platform", Tb @ T_box, size, kind="box")
    if cw.cfg.front_plane:
        y_front = -cw.cfg.front_plane_offset_m
        cw.add_front_plane(to_base(world, np.array([[0.0, y_front, 1.0]]))[0], Tb[:3, :3] @ np.array([0.0, -1.0, 0.0]))
    pts = organ_surface_points(world.vine) if vine_points_world is None else vine_points_world
    cw.set_vine_points(to_base(world, pts))
    return cw
