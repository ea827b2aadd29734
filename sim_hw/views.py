"""Camera poses in the simulated world: look-at, region views and views sampled as the robot sees the vine."""

from __future__ import annotations

import numpy as np

from sim_hw.vine import RegionTruth, Vine


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """T_world_camera of an optical frame at eye looking at target (z forward, x right, y down)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    n = np.linalg.norm(z)
    if n < 1e-9:
        raise ValueError("look_at: eye and target coincide")
    z /= n
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, np.array([1.0, 0.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def region_target(region: RegionTruth, above_m: float = 0.06) -> np.ndarray:
    return region.origin + np.array([0.0, 0.0, above_m])


def region_view(region: RegionTruth, distance_m: float = 0.35) -> np.ndarray:
    """Facing a region from the robot side of the row (y < 0) at the given distance."""
    target = region_target(region)
    return look_at(target + np.array([0.0, -distance_m, 0.0]), target)


def vine_view(vine: Vine, distance_m: float = 0.5) -> np.ndarray:
    """Facing the middle of the cordon from the robot side."""
    xs = np.concatenate([o.points[:, 0] for o in vine.of_kind("cordon")])
    zc = float(np.median(np.concatenate([o.points[:, 2] for o in vine.of_kind("cordon")])))
    target = np.array([(xs.min() + xs.max()) / 2, 0.0, zc + 0.08])
    return look_at(target + np.array([0.0, -distance_m, 0.0]), target)


def sample_robot_view(vine: Vine, regions: list[RegionTruth], rng: np.random.Generator,
                      distance_m: tuple[float, float] = (0.2, 0.5), jitter_deg: float = 12.0,
                      roll_deg: float = 8.0) -> np.ndarray:
    """A view the way the robot sees the vine: 20-50 cm from a region, facing the cordon, with jitter."""
    if regions:
        r = regions[int(rng.integers(len(regions)))]
        target = region_target(r, float(rng.uniform(0.0, 0.15)))
    else:
        target = vine_view(vine)[:3, 3] + np.array([0.0, 0.5, 0.0])
    d = float(rng.uniform(*distance_m))
    yaw = np.radians(rng.uniform(-jitter_deg, jitter_deg))
    pitch = np.radians(rng.uniform(-jitter_deg, jitter_deg))
    direction = np.array([np.sin(yaw) * np.cos(pitch), np.cos(yaw) * np.cos(pitch), np.sin(pitch)])
    eye = target - d * direction
    T = look_at(eye, target + rng.normal(0.0, 0.02, 3))
    roll = np.radians(rng.uniform(-roll_deg, roll_deg))
    c, s = np.cos(roll), np.sin(roll)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, :3] = T[:3, :3] @ Rz
    return T
