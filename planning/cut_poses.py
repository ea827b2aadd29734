"""Shears poses for a pruning point: search angular deltas around three axes, reject and rank.

Convention (``shears_tcp``): z is the approach axis, the jaws open along x, so the organ must run
along y, through the opening. The nominal pose approaches horizontally from the robot side of the row,
perpendicular to the organ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.config import TaskConfig


@dataclass
class CutPose:
    T: np.ndarray  # T_base_tcp
    yaw_deg: float
    pitch_deg: float
    roll_deg: float
    flipped: bool
    straddle_deg: float  # angle between the organ axis and the tcp y axis
    behind_deg: float  # angle between the approach and the into-row direction
    score: float
    q: np.ndarray | None = None
    slide_m: float = 0.0  # offset of the pose's point from the pruning point along the organ (m)


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0))))


def _deltas(cfg: TaskConfig) -> list[tuple[float, float, float, bool, float]]:
    out = []
    for flipped in (False, True):
        for yaw in cfg.cut_yaw_deg:
            for pitch in cfg.cut_pitch_deg:
                for roll in cfg.cut_roll_deg:
                    score = abs(yaw) + 1.2 * abs(pitch) + abs(roll) + (5.0 if flipped else 0.0)
                    out.append((yaw, pitch, roll, flipped, score))
    out.sort(key=lambda d: d[4])
    return out


def iter_cut_pose_candidates(point: np.ndarray, axis: np.ndarray, into_row: np.ndarray, cfg: TaskConfig | None = None,
                             straddle_max_deg: float = 50.0):
    """Candidate poses, best first (yielded lazily); poses that do not straddle the organ or that come
    from behind the plant are skipped (IK and collision are the caller's checks)."""
    cfg = cfg or TaskConfig()
    point = np.asarray(point, float)
    axis = np.asarray(axis, float)
    into_row = np.asarray(into_row, float)
    for name, v in (("point", point), ("axis", axis), ("into_row", into_row)):
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"cut target {name}: expected 3 finite numbers, got {v!r}")
    if np.linalg.norm(axis) < 1e-9:
        raise ValueError("cut target axis: must not be zero")
    a = axis / np.linalg.norm(axis)
    r = into_row / np.linalg.norm(into_row)
    z0 = r - (r @ a) * a
    if np.linalg.norm(z0) < 0.2:  # the organ points at the robot: approach from above instead
        z0 = np.cross(a, np.cross([0.0, 0.0, -1.0], a))
    z0 /= np.linalg.norm(z0)
    for yaw, pitch, roll, flipped, score in _deltas(cfg):
        y0 = -a if flipped else a
        z1 = _rot(a, np.radians(yaw)) @ z0
        Rp = _rot(np.cross(y0, z1), np.radians(pitch))
        z2, y2 = Rp @ z1, Rp @ y0
        y3 = _rot(z2, np.radians(roll)) @ y2
        straddle = min(_angle(y3, a), _angle(y3, -a))
        behind = _angle(z2, r)
        if straddle > straddle_max_deg or behind > cfg.behind_limit_deg:
            continue
        T = np.eye(4)
        T[:3, :3] = np.column_stack([np.cross(y3, z2), y3, z2])
        T[:3, 3] = point
        yield CutPose(T, yaw, pitch, roll, flipped, straddle, behind, score)


def cut_pose_candidates(point: np.ndarray, axis: np.ndarray, into_row: np.ndarray, cfg: TaskConfig | None = None,
                        straddle_max_deg: float = 50.0) -> list[CutPose]:
    """Every candidate pose, best first (see ``iter_cut_pose_candidates``)."""
    return list(iter_cut_pose_candidates(point, axis, into_row, cfg, straddle_max_deg))


def back_off(T: np.ndarray, d: float, tilt_deg: float = 0.0, side: int = 0) -> np.ndarray:
    """The pose moved d metres back (away from the organ), along its own -z axis tilted by ``tilt_deg`` towards the
    tool's side ``side`` (0: +x, 1: +y, 2: -x, 3: -y); the orientation is kept."""
    t = np.radians(tilt_deg)
    lateral = (T[:3, 0], T[:3, 1], -T[:3, 0], -T[:3, 1])[side % 4]
    out = T.copy()
    out[:3, 3] = T[:3, 3] + d * (-np.cos(t) * T[:3, 2] + np.sin(t) * lateral)
    return out


def translate_along_tool(T: np.ndarray, d: float) -> np.ndarray:
    """The pose moved d metres along its own z axis (negative: backwards, away from the organ)."""
    out = T.copy()
    out[:3, 3] = T[:3, 3] + d * T[:3, 2]
    return out
