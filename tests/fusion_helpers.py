"""Small synthetic inputs for the fusion tests: frames, masks, vine-like point sets and pose errors."""

from __future__ import annotations

import numpy as np

from perception.types import CameraIntrinsics, Instance, RGBDFrame

K_SMALL = CameraIntrinsics.from_hfov(64, 48, 87.0)


def frame(depth: np.ndarray | float, K: CameraIntrinsics = K_SMALL, T: np.ndarray | None = None,
          extras: dict | None = None) -> RGBDFrame:
    """A frame with the given depth image (or a constant depth) and pose ``T_base_camera``."""
    d = np.full((K.height, K.width), depth, np.float32) if np.isscalar(depth) else np.asarray(depth, np.float32)
    return RGBDFrame(np.zeros((K.height, K.width, 3), np.uint8), d, K, np.eye(4) if T is None else T, 0.0,
                     extras or {})


def box(K: CameraIntrinsics, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray:
    m = np.zeros((K.height, K.width), bool)
    m[rows[0]:rows[1], cols[0]:cols[1]] = True
    return m


def instance(K: CameraIntrinsics, rows: tuple[int, int], cols: tuple[int, int], cls: str = "cane", score: float = 0.9,
             id: int = 1) -> Instance:
    return Instance(cls, box(K, rows, cols), score, id)


def rotation(axis: np.ndarray, deg: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    Kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    t = np.radians(deg)
    return np.eye(3) + np.sin(t) * Kx + (1 - np.cos(t)) * Kx @ Kx


def perturbation(rng: np.random.Generator, mm: float, deg: float, pivot: np.ndarray) -> np.ndarray:
    """A rigid error of ``mm`` along a random direction and ``deg`` about a random axis through ``pivot``."""
    T = np.eye(4)
    R = rotation(rng.normal(size=3), deg)
    d = rng.normal(size=3)
    T[:3, :3] = R
    T[:3, 3] = pivot - R @ pivot + d / np.linalg.norm(d) * mm / 1000.0
    return T


def apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ T[:3, :3].T + T[:3, 3]


def cylinder(rng: np.random.Generator, a: np.ndarray, b: np.ndarray, r: float, n: int) -> np.ndarray:
    """Points on the surface of a cylinder from a to b with radius r."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis = (b - a) / np.linalg.norm(b - a)
    ref = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(axis, ref)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    t = rng.uniform(0, 1, n)[:, None]
    phi = rng.uniform(0, 2 * np.pi, n)[:, None]
    return a + t * (b - a) + r * (np.cos(phi) * u + np.sin(phi) * v)


def vine_like(rng: np.random.Generator, n: int = 4000) -> np.ndarray:
    """A cordon along x with three canes and a spur at various angles (m, around (0, 0.4, 0.45))."""
    c = np.array([0.0, 0.40, 0.45])
    parts = [
        cylinder(rng, c + [-0.15, 0, 0], c + [0.15, 0, 0], 0.022, n),
        cylinder(rng, c + [-0.08, 0, 0.02], c + [-0.10, -0.02, 0.22], 0.005, n // 2),
        cylinder(rng, c + [0.02, 0, 0.02], c + [0.08, 0.03, 0.20], 0.006, n // 2),
        cylinder(rng, c + [0.10, 0, 0.02], c + [0.13, -0.04, 0.16], 0.004, n // 2),
        cylinder(rng, c + [0.05, -0.01, -0.02], c + [0.07, -0.06, -0.10], 0.007, n // 2),
    ]
    return np.vstack(parts)
