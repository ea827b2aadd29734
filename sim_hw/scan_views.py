"""Camera poses of the thesis' scan of a pruning region (thesis 6.2.1), directly in the world frame.

The camera orbits the region target at a fixed distance on a square of yaw x pitch (10 deg left and right,
5 deg up and down by default), looking at the target the whole time; ``n_views`` poses are spread evenly along
the square's perimeter starting at its top-left corner. This gives the benchmark the views the plan-to-scan
task captures without planning the arm's motion (the arm's reachability is the planner's business).
"""

from __future__ import annotations

import numpy as np

from sim_hw.views import look_at

SCAN_YAW_DEG = 10.0  # the thesis' square: yaw half-width (deg)
SCAN_PITCH_DEG = 5.0  # ... and pitch half-height (deg)


def square_scan_angles(n_views: int = 12, yaw_deg: float = SCAN_YAW_DEG, pitch_deg: float = SCAN_PITCH_DEG) -> np.ndarray:
    """(n_views, 2) yaw and pitch (deg) evenly spaced along the square's perimeter, clockwise from top-left."""
    if n_views < 1:
        raise ValueError(f"n_views: expected at least 1, got {n_views}")
    corners = np.array([[-yaw_deg, pitch_deg], [yaw_deg, pitch_deg], [yaw_deg, -pitch_deg], [-yaw_deg, -pitch_deg],
                        [-yaw_deg, pitch_deg]], float)
    seg = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 0:
        return np.zeros((n_views, 2))
    s = np.arange(n_views) * cum[-1] / n_views
    return np.column_stack([np.interp(s, cum, corners[:, 0]), np.interp(s, cum, corners[:, 1])])


def square_scan_views(target: np.ndarray, distance_m: float = 0.30, n_views: int = 12, yaw_deg: float = SCAN_YAW_DEG,
                      pitch_deg: float = SCAN_PITCH_DEG, facing: np.ndarray | None = None) -> list[np.ndarray]:
    """``T_world_camera`` of each view of the scan of ``target``.

    ``facing`` is the horizontal direction the camera looks along at zero yaw and pitch (default +y: from the
    robot's side of the row towards the cordon); positive pitch looks down on the target.
    """
    target = np.asarray(target, float)
    f = np.array([0.0, 1.0, 0.0]) if facing is None else np.asarray(facing, float)
    f = f - np.array([0.0, 0.0, f[2]])
    if np.linalg.norm(f) < 1e-9:
        raise ValueError("facing: expected a horizontal direction")
    f /= np.linalg.norm(f)
    side = np.cross(f, [0.0, 0.0, 1.0])  # to the camera's right
    out = []
    for yaw, pitch in np.radians(square_scan_angles(n_views, yaw_deg, pitch_deg)):
        d = np.cos(pitch) * (np.cos(yaw) * f + np.sin(yaw) * side) - np.sin(pitch) * np.array([0.0, 0.0, 1.0])
        out.append(look_at(target - distance_m * d, target))
    return out
