"""The names of the robot's frames, as Kinova's description and realsense2_camera name them, plus the blade centre.

Every package names a frame through these constants; the transforms themselves come from the robot model
(``planning.robot_model.RobotModel.fk``), never from link lengths copied into code."""

from __future__ import annotations

BASE = "base_link"  # the arm's base: every pose the mission computes is expressed here
END_EFFECTOR = "end_effector_link"  # Kinova's tool flange, where the shears bracket is mounted
SHEARS_TCP = "shears_tcp"  # the blade centre: z is the tool (approach) axis, the blades close in its x-z plane
CAMERA_OPTICAL = "camera_color_optical_frame"  # the D405's colour optical frame (z forward, x right, y down)
